//! The wgpu side of the 3D view, after egui's `custom3d_wgpu` demo: the pipelines and static
//! meshes are created once ([`View3dResources::install`]) and kept in egui-wgpu's
//! `Renderer::callback_resources`; each frame the view hands egui a [`View3dCallback`] that
//! carries only the uniforms and the plain instance data of the scene, which `prepare` uploads
//! into grow-only buffers and `paint` draws inside egui's own render pass.
//!
//! # Matching egui's render pass
//! The callback draws into the render pass eframe opens for the window, so every pipeline must
//! use that pass's colour format, depth(-stencil) format and sample count, or wgpu rejects the
//! draw. egui-wgpu 0.37 does not expose the latter two after start-up (`RenderState` has
//! `target_format` only; `Renderer`'s `RendererOptions` are private), so they are derived the
//! way eframe 0.37 derives them (`native/wgpu_integration.rs`):
//! `RendererOptions { msaa_samples: native_options.multisampling as u32,
//! depth_stencil_format: egui_wgpu::depth_format_from_bits(native_options.depth_buffer,
//! native_options.stencil_buffer) }`, and egui's own pipeline uses `msaa_samples.max(1)`
//! samples. [`RenderTarget::for_native_options`] repeats exactly that; the app must pass the
//! same `depth_buffer` / `stencil_buffer` / `multisampling` it puts in its `NativeOptions`
//! (or use [`configure_native_options`], which writes the defaults the view expects).

use std::collections::HashMap;

use bytemuck::{Pod, Zeroable};
use egui_wgpu::wgpu;
use egui_wgpu::wgpu::util::DeviceExt as _;

use super::mesh::{CYLINDER_SEGMENTS, MeshVertex, unit_cylinder};

/// Depth-buffer bits the view asks the app for (`NativeOptions::depth_buffer`).
pub const DEPTH_BUFFER_BITS: u8 = 24;

/// MSAA sample count the view asks the app for (`NativeOptions::multisampling`).
pub const MULTISAMPLING: u16 = 1;

/// The colour format, depth format and sample count of the render pass the view draws into.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RenderTarget {
    /// Colour attachment format (`RenderState::target_format`).
    pub color_format: wgpu::TextureFormat,
    /// Depth(-stencil) attachment format; `None` when the pass has no depth buffer, in which
    /// case the view draws without depth testing (coils, then points, then lines) and says so.
    pub depth_format: Option<wgpu::TextureFormat>,
    /// Samples per pixel (1 = no MSAA).
    pub msaa_samples: u32,
}

impl RenderTarget {
    /// The pass eframe 0.37's wgpu painter opens for `NativeOptions { depth_buffer,
    /// stencil_buffer, multisampling, .. }` on a surface of `color_format` (see the module
    /// docs for where this comes from).
    pub fn for_native_options(
        color_format: wgpu::TextureFormat,
        depth_buffer: u8,
        stencil_buffer: u8,
        multisampling: u16,
    ) -> Self {
        Self {
            color_format,
            depth_format: egui_wgpu::depth_format_from_bits(depth_buffer, stencil_buffer),
            msaa_samples: u32::from(multisampling).max(1),
        }
    }

    /// The pass for [`DEPTH_BUFFER_BITS`], no stencil and [`MULTISAMPLING`].
    pub fn default_for(color_format: wgpu::TextureFormat) -> Self {
        Self::for_native_options(color_format, DEPTH_BUFFER_BITS, 0, MULTISAMPLING)
    }

    /// The egui-wgpu `RendererOptions` for this target (what a test harness or a hand-made
    /// `RenderState` must be created with so that its pass matches the pipelines).
    pub fn renderer_options(&self) -> egui_wgpu::RendererOptions {
        egui_wgpu::RendererOptions {
            msaa_samples: self.msaa_samples,
            depth_stencil_format: self.depth_format,
            ..Default::default()
        }
    }
}

/// Sets the depth buffer and MSAA of eframe's `NativeOptions` to what [`super::View3d::new`]
/// builds its pipelines for ([`DEPTH_BUFFER_BITS`], no stencil, [`MULTISAMPLING`]).
pub fn configure_native_options(options: &mut eframe::NativeOptions) {
    options.depth_buffer = DEPTH_BUFFER_BITS;
    options.stencil_buffer = 0;
    options.multisampling = MULTISAMPLING;
}

static OPAQUE_PIPELINES: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether the coils and grid points are drawn without blending. Both are opaque (alpha 1), so
/// the result is the same; blending makes a software rasteriser read every covered pixel back.
pub fn opaque_pipelines() -> bool {
    OPAQUE_PIPELINES.load(std::sync::atomic::Ordering::Relaxed)
}

/// Sets [`opaque_pipelines`] (the frame-budget comparison switches it per frame).
pub fn set_opaque_pipelines(on: bool) {
    OPAQUE_PIPELINES.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// The uniform block shared by all pipelines (`Uniforms` in `assets/view3d.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Uniforms {
    /// Projection × view.
    pub clip_from_world: [[f32; 4]; 4],
    /// Eye position (m), w unused.
    pub eye: [f32; 4],
    /// Screen-right direction in world, w unused.
    pub cam_right: [f32; 4],
    /// Screen-up direction in world, w unused.
    pub cam_up: [f32; 4],
    /// Unit direction towards the light; w: ambient fraction.
    pub light_dir: [f32; 4],
    /// Viewport size in physical pixels.
    pub viewport_px: [f32; 2],
    /// 1 when the shader must encode sRGB (non-sRGB target), else 0.
    pub encode_srgb: u32,
    /// Padding to 16 bytes.
    pub _pad: u32,
}

/// One coil instance: `world_from_local` places the unit cylinder (columns: radius·u,
/// radius·w, height·axis, centre); colour linear premultiplied; `params[0]` highlight 0…1.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct CoilGpu {
    /// Column-major placement of the unit cylinder.
    pub world_from_local: [[f32; 4]; 4],
    /// Linear premultiplied RGBA.
    pub color: [f32; 4],
    /// x: highlight strength.
    pub params: [f32; 4],
}

/// One grid-point instance: centre and radius (m), colour.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct PointGpu {
    /// xyz centre (m), w radius (m).
    pub position_radius: [f32; 4],
    /// Linear premultiplied RGBA.
    pub color: [f32; 4],
}

/// One line-segment instance.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct SegmentGpu {
    /// xyz start (m), w width (physical pixels).
    pub a_width: [f32; 4],
    /// xyz end (m).
    pub b: [f32; 4],
    /// Linear premultiplied RGBA.
    pub color: [f32; 4],
}

/// Everything one frame of one view draws: plain data, built by the view on the CPU.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameData {
    /// Uniforms.
    pub uniforms: Uniforms,
    /// Coil instances.
    pub coils: Vec<CoilGpu>,
    /// Grid-point and handle instances.
    pub points: Vec<PointGpu>,
    /// Line-segment instances.
    pub segments: Vec<SegmentGpu>,
}

impl Default for Uniforms {
    fn default() -> Self {
        Self::zeroed()
    }
}

/// A vertex/instance buffer that is reused every frame and only ever grows (to the next power
/// of two), so steady dragging allocates nothing on the GPU.
struct GrowBuffer {
    buffer: wgpu::Buffer,
    capacity: u64,
    label: &'static str,
}

impl GrowBuffer {
    fn new(device: &wgpu::Device, label: &'static str, capacity: u64) -> Self {
        let capacity = capacity.max(256);
        Self {
            buffer: Self::create(device, label, capacity),
            capacity,
            label,
        }
    }

    fn create(device: &wgpu::Device, label: &'static str, size: u64) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, bytes: &[u8]) {
        let len = bytes.len() as u64;
        if len > self.capacity {
            self.capacity = len.next_power_of_two();
            self.buffer = Self::create(device, self.label, self.capacity);
        }
        if len > 0 {
            queue.write_buffer(&self.buffer, 0, bytes);
        }
    }
}

/// Per-view GPU state (several `View3d`s may be shown at once).
struct ViewBuffers {
    uniform_buffer: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    coils: GrowBuffer,
    points: GrowBuffer,
    segments: GrowBuffer,
}

/// The pipelines, static meshes and per-view buffers, stored once in
/// `egui_wgpu::Renderer::callback_resources`.
pub struct View3dResources {
    target: RenderTarget,
    bind_group_layout: wgpu::BindGroupLayout,
    mesh_pipeline: wgpu::RenderPipeline,
    point_pipeline: wgpu::RenderPipeline,
    segment_pipeline: wgpu::RenderPipeline,
    /// The coils and points without blending ([`opaque_pipelines`]).
    opaque: [wgpu::RenderPipeline; 2],
    cylinder_vertices: wgpu::Buffer,
    cylinder_indices: wgpu::Buffer,
    cylinder_index_count: u32,
    views: HashMap<u64, ViewBuffers>,
}

impl View3dResources {
    /// Creates the pipelines for `target` and stores them in the render state's callback
    /// resources, unless resources for the same target are already there (a second view, or
    /// the app re-created). Called once from `View3d::new`, never per frame.
    pub fn install(render_state: &egui_wgpu::RenderState, target: RenderTarget) {
        let mut renderer = render_state.renderer.write();
        if renderer
            .callback_resources
            .get::<View3dResources>()
            .is_some_and(|r| r.target == target)
        {
            return;
        }
        let resources = Self::new(&render_state.device, target);
        renderer.callback_resources.insert(resources);
    }

    /// The target the installed pipelines were built for, if any.
    pub fn installed_target(render_state: &egui_wgpu::RenderState) -> Option<RenderTarget> {
        render_state
            .renderer
            .read()
            .callback_resources
            .get::<View3dResources>()
            .map(|r| r.target)
    }

    fn new(device: &wgpu::Device, target: RenderTarget) -> Self {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("emtsim view3d"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../../../assets/view3d.wgsl").into()),
        });
        let bind_group_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("emtsim view3d uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(size_of::<Uniforms>() as u64),
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("emtsim view3d"),
            bind_group_layouts: &[Some(&bind_group_layout)],
            immediate_size: 0,
        });

        let mesh_vertex_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let coil_attrs = wgpu::vertex_attr_array![
            2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4,
            6 => Float32x4, 7 => Float32x4
        ];
        let point_attrs = wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4];
        let segment_attrs =
            wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4, 2 => Float32x4];

        let make = |label: &str,
                    vs: &str,
                    fs: &str,
                    buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                    cull: Option<wgpu::Face>,
                    blend: wgpu::BlendState| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: cull,
                    front_face: wgpu::FrontFace::Ccw,
                    ..Default::default()
                },
                depth_stencil: target.depth_format.map(|format| wgpu::DepthStencilState {
                    format,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: target.msaa_samples,
                    mask: !0,
                    alpha_to_coverage_enabled: false,
                },
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: target.color_format,
                        blend: Some(blend),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };

        let mesh_buffers = [
            Some(wgpu::VertexBufferLayout {
                array_stride: size_of::<MeshVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &mesh_vertex_attrs,
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: size_of::<CoilGpu>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &coil_attrs,
            }),
        ];
        let point_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: size_of::<PointGpu>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &point_attrs,
        })];
        let opaque = [
            make(
                "emtsim view3d coils (opaque)",
                "vs_mesh",
                "fs_mesh",
                &mesh_buffers,
                Some(wgpu::Face::Back),
                wgpu::BlendState::REPLACE,
            ),
            make(
                "emtsim view3d points (opaque)",
                "vs_point",
                "fs_point",
                &point_buffers,
                None,
                wgpu::BlendState::REPLACE,
            ),
        ];
        let mesh_pipeline = make(
            "emtsim view3d coils",
            "vs_mesh",
            "fs_mesh",
            &[
                Some(wgpu::VertexBufferLayout {
                    array_stride: size_of::<MeshVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &mesh_vertex_attrs,
                }),
                Some(wgpu::VertexBufferLayout {
                    array_stride: size_of::<CoilGpu>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &coil_attrs,
                }),
            ],
            Some(wgpu::Face::Back),
            wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING,
        );
        let point_pipeline = make(
            "emtsim view3d points",
            "vs_point",
            "fs_point",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: size_of::<PointGpu>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &point_attrs,
            })],
            None,
            wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING,
        );
        let segment_pipeline = make(
            "emtsim view3d segments",
            "vs_segment",
            "fs_segment",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: size_of::<SegmentGpu>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &segment_attrs,
            })],
            None,
            wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING,
        );

        let (vertices, indices) = unit_cylinder(CYLINDER_SEGMENTS);
        let cylinder_vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("emtsim view3d cylinder vertices"),
            contents: bytemuck::cast_slice(&vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        // Pad the index data to a multiple of 4 bytes (wgpu's copy alignment).
        let mut index_data = indices.clone();
        if index_data.len() % 2 == 1 {
            index_data.push(0);
        }
        let cylinder_indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("emtsim view3d cylinder indices"),
            contents: bytemuck::cast_slice(&index_data),
            usage: wgpu::BufferUsages::INDEX,
        });

        Self {
            target,
            bind_group_layout,
            mesh_pipeline,
            point_pipeline,
            segment_pipeline,
            opaque,
            cylinder_vertices,
            cylinder_indices,
            cylinder_index_count: indices.len() as u32,
            views: HashMap::new(),
        }
    }

    fn view_buffers(&mut self, device: &wgpu::Device, view_id: u64) -> &mut ViewBuffers {
        let layout = &self.bind_group_layout;
        self.views.entry(view_id).or_insert_with(|| {
            let uniform_buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("emtsim view3d uniforms"),
                size: size_of::<Uniforms>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("emtsim view3d uniforms"),
                layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform_buffer.as_entire_binding(),
                }],
            });
            ViewBuffers {
                uniform_buffer,
                bind_group,
                coils: GrowBuffer::new(device, "emtsim view3d coil instances", 64 * 96),
                points: GrowBuffer::new(device, "emtsim view3d point instances", 1024 * 32),
                segments: GrowBuffer::new(device, "emtsim view3d segment instances", 1024 * 48),
            }
        })
    }
}

/// The per-frame paint callback of one view: its id and the frame's plain data.
pub struct View3dCallback {
    /// Which view's buffers to use.
    pub view_id: u64,
    /// What to draw.
    pub frame: FrameData,
}

impl egui_wgpu::CallbackTrait for View3dCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen_descriptor: &egui_wgpu::ScreenDescriptor,
        _egui_encoder: &mut wgpu::CommandEncoder,
        callback_resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(resources) = callback_resources.get_mut::<View3dResources>() else {
            return Vec::new();
        };
        let mut uniforms = self.frame.uniforms;
        uniforms.encode_srgb = u32::from(!resources.target.color_format.is_srgb());
        let view = resources.view_buffers(device, self.view_id);
        queue.write_buffer(&view.uniform_buffer, 0, bytemuck::bytes_of(&uniforms));
        view.coils
            .upload(device, queue, bytemuck::cast_slice(&self.frame.coils));
        view.points
            .upload(device, queue, bytemuck::cast_slice(&self.frame.points));
        view.segments
            .upload(device, queue, bytemuck::cast_slice(&self.frame.segments));
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        callback_resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(resources) = callback_resources.get::<View3dResources>() else {
            return;
        };
        let Some(view) = resources.views.get(&self.view_id) else {
            return;
        };
        render_pass.set_bind_group(0, &view.bind_group, &[]);
        let n_coils = self.frame.coils.len() as u32;
        if n_coils > 0 {
            render_pass.set_pipeline(if opaque_pipelines() {
                &resources.opaque[0]
            } else {
                &resources.mesh_pipeline
            });
            render_pass.set_vertex_buffer(0, resources.cylinder_vertices.slice(..));
            render_pass.set_vertex_buffer(1, view.coils.buffer.slice(..));
            render_pass.set_index_buffer(
                resources.cylinder_indices.slice(..),
                wgpu::IndexFormat::Uint16,
            );
            render_pass.draw_indexed(0..resources.cylinder_index_count, 0, 0..n_coils);
        }
        let n_points = self.frame.points.len() as u32;
        if n_points > 0 {
            render_pass.set_pipeline(if opaque_pipelines() {
                &resources.opaque[1]
            } else {
                &resources.point_pipeline
            });
            render_pass.set_vertex_buffer(0, view.points.buffer.slice(..));
            render_pass.draw(0..6, 0..n_points);
        }
        let n_segments = self.frame.segments.len() as u32;
        if n_segments > 0 {
            render_pass.set_pipeline(&resources.segment_pipeline);
            render_pass.set_vertex_buffer(0, view.segments.buffer.slice(..));
            render_pass.draw(0..6, 0..n_segments);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gpu_structs_match_the_shader_layout() {
        // Sizes the WGSL declarations imply (std140-like uniform, packed vertex attributes).
        assert_eq!(size_of::<Uniforms>(), 64 + 4 * 16 + 8 + 4 + 4);
        assert_eq!(size_of::<Uniforms>() % 16, 0);
        assert_eq!(size_of::<CoilGpu>(), 6 * 16);
        assert_eq!(size_of::<PointGpu>(), 2 * 16);
        assert_eq!(size_of::<SegmentGpu>(), 3 * 16);
        assert_eq!(size_of::<MeshVertex>(), 24);
    }

    #[test]
    fn target_follows_eframe_rules() {
        let f = wgpu::TextureFormat::Bgra8Unorm;
        let t = RenderTarget::for_native_options(f, 24, 0, 4);
        assert_eq!(t.depth_format, Some(wgpu::TextureFormat::Depth24Plus));
        assert_eq!(t.msaa_samples, 4);
        let none = RenderTarget::for_native_options(f, 0, 0, 0);
        assert_eq!((none.depth_format, none.msaa_samples), (None, 1));
        let ds = RenderTarget::for_native_options(f, 24, 8, 1);
        assert_eq!(
            ds.depth_format,
            Some(wgpu::TextureFormat::Depth24PlusStencil8)
        );
    }

    #[test]
    fn shader_parses_and_validates() {
        // naga is what wgpu compiles WGSL with; validating here catches shader errors without
        // a GPU.
        let module = naga::front::wgsl::parse_str(include_str!("../../../assets/view3d.wgsl"))
            .expect("WGSL parses");
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .expect("WGSL validates");
    }
}
