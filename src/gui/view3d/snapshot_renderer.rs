//! An egui_kittest renderer whose render pass has the depth buffer and MSAA the 3D view needs
//! (kittest's own `WgpuTestRenderer` renders into a pass without depth and with one sample,
//! which the view's depth-tested pipelines cannot draw into). Only built with the `snapshots`
//! feature; used by the rendering snapshot tests of the view and of the app.
//!
//! It does what `egui_kittest::wgpu::WgpuTestRenderer::render` does — tessellate, update
//! buffers (which runs the paint callbacks' `prepare`), one render pass, read back — with an
//! MSAA colour target resolved into the read-back texture and a depth attachment cleared to 1.

use std::sync::mpsc::channel;
use std::time::Duration;

use egui_wgpu::wgpu;

use super::RenderTarget;

/// How long to wait for the (software) GPU to finish a frame.
const WAIT: Duration = Duration::from_secs(30);

/// A kittest renderer with depth + MSAA (see the module docs).
pub struct DepthMsaaRenderer {
    /// The render state; give a clone to [`super::View3d::new_with_target`].
    pub render_state: egui_wgpu::RenderState,
    /// The pass format the state was created for.
    pub target: RenderTarget,
    /// What the colour target is cleared to before egui draws (gamma-space RGBA, as
    /// `eframe::App::clear_color` gives it); transparent black unless set.
    pub clear_color: [f32; 4],
}

impl DepthMsaaRenderer {
    /// Creates a headless render state on kittest's preferred adapter (a software rasteriser
    /// such as lavapipe where there is one), with [`DEPTH_BUFFER_BITS`](super::DEPTH_BUFFER_BITS)
    /// and `msaa_samples` samples.
    pub fn new(msaa_samples: u32) -> Self {
        // RenderState::create without a surface picks Rgba8Unorm as the target format.
        let probe = RenderTarget::for_native_options(
            wgpu::TextureFormat::Rgba8Unorm,
            super::DEPTH_BUFFER_BITS,
            0,
            msaa_samples as u16,
        );
        let render_state = egui_kittest::wgpu::create_render_state(
            egui_kittest::wgpu::default_wgpu_setup(),
            egui_wgpu::RendererOptions {
                dithering: false,
                predictable_texture_filtering: true,
                ..probe.renderer_options()
            },
        );
        let target = RenderTarget {
            color_format: render_state.target_format,
            ..probe
        };
        Self {
            render_state,
            target,
            clear_color: [0.0; 4],
        }
    }

    /// Adapter name and backend, for test logs.
    pub fn adapter_summary(&self) -> String {
        let i = self.render_state.adapter.get_info();
        format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
    }
}

impl egui_kittest::TestRenderer for DepthMsaaRenderer {
    fn handle_delta(&mut self, delta: &mut egui::TexturesDelta) {
        let mut renderer = self.render_state.renderer.write();
        for (id, images) in delta.set.drain() {
            for image in images {
                renderer.update_texture(
                    &self.render_state.device,
                    &self.render_state.queue,
                    id,
                    &image,
                );
            }
        }
        for id in delta.free.drain() {
            renderer.free_texture(&id);
        }
    }

    fn render(
        &mut self,
        ctx: &egui::Context,
        output: &egui::FullOutput,
    ) -> Result<image::RgbaImage, String> {
        let rs = &self.render_state;
        let device = &rs.device;
        let mut renderer = rs.renderer.write();
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("view3d snapshot"),
        });
        let size = ctx.content_rect().size() * ctx.pixels_per_point();
        let screen = egui_wgpu::ScreenDescriptor {
            pixels_per_point: ctx.pixels_per_point(),
            size_in_pixels: [size.x.round() as u32, size.y.round() as u32],
        };
        let tessellated = ctx.tessellate(output.shapes.clone(), ctx.pixels_per_point());
        let user_buffers =
            renderer.update_buffers(device, &rs.queue, &mut encoder, &tessellated, &screen);

        let extent = wgpu::Extent3d {
            width: screen.size_in_pixels[0],
            height: screen.size_in_pixels[1],
            depth_or_array_layers: 1,
        };
        let texture = |label, samples, format, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: extent,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let resolved = texture(
            "view3d snapshot colour",
            1,
            rs.target_format,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let resolved_view = resolved.create_view(&Default::default());
        let msaa = (self.target.msaa_samples > 1).then(|| {
            texture(
                "view3d snapshot msaa",
                self.target.msaa_samples,
                rs.target_format,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
            .create_view(&Default::default())
        });
        let depth = self.target.depth_format.map(|f| {
            texture(
                "view3d snapshot depth",
                self.target.msaa_samples,
                f,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
            .create_view(&Default::default())
        });
        {
            let (view, resolve_target) = match &msaa {
                Some(m) => (m, Some(&resolved_view)),
                None => (&resolved_view, None),
            };
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("view3d snapshot pass"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view,
                        resolve_target,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color {
                                r: self.clear_color[0] as f64,
                                g: self.clear_color[1] as f64,
                                b: self.clear_color[2] as f64,
                                a: self.clear_color[3] as f64,
                            }),
                            store: wgpu::StoreOp::Store,
                        },
                        depth_slice: None,
                    })],
                    depth_stencil_attachment: depth.as_ref().map(|view| {
                        wgpu::RenderPassDepthStencilAttachment {
                            view,
                            depth_ops: Some(wgpu::Operations {
                                load: wgpu::LoadOp::Clear(1.0),
                                store: wgpu::StoreOp::Discard,
                            }),
                            stencil_ops: None,
                        }
                    }),
                    ..Default::default()
                })
                .forget_lifetime();
            renderer.render(&mut pass, &tessellated, &screen);
        }
        rs.queue.submit(
            user_buffers
                .into_iter()
                .chain(std::iter::once(encoder.finish())),
        );
        device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(WAIT),
            })
            .map_err(|e| format!("poll: {e}"))?;
        read_back(device, &rs.queue, &resolved)
    }
}

/// Copies an RGBA8 texture into an image (rows padded to wgpu's 256-byte alignment on the GPU).
fn read_back(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    texture: &wgpu::Texture,
) -> Result<image::RgbaImage, String> {
    let (w, h) = (texture.width(), texture.height());
    let unpadded = 4 * w as usize;
    let padded = unpadded.div_ceil(256) * 256;
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("view3d snapshot read-back"),
        size: (padded * h as usize) as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded as u32),
                rows_per_image: None,
            },
        },
        texture.size(),
    );
    let index = queue.submit(std::iter::once(encoder.finish()));
    let slice = buffer.slice(..);
    let (tx, rx) = channel();
    slice.map_async(wgpu::MapMode::Read, move |r| drop(tx.send(r)));
    device
        .poll(wgpu::PollType::Wait {
            submission_index: Some(index),
            timeout: Some(WAIT),
        })
        .map_err(|e| format!("poll: {e}"))?;
    rx.recv()
        .map_err(|e| e.to_string())?
        .map_err(|e| e.to_string())?;
    let data = slice.get_mapped_range().map_err(|e| format!("{e:?}"))?;
    let mut pixels = Vec::with_capacity(unpadded * h as usize);
    for row in data.chunks_exact(padded) {
        pixels.extend_from_slice(&row[..unpadded]);
    }
    let mut image = image::RgbaImage::from_raw(w, h, pixels).ok_or("image size")?;
    if matches!(
        texture.format(),
        wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
    ) {
        for p in image.pixels_mut() {
            p.0.swap(0, 2);
        }
    }
    Ok(image)
}
