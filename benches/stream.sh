#!/usr/bin/env bash
# Benchmark of `emtsim stream` (README "emtsim stream"): the stream pinned to one core with four
# clients (Python, on the other core) that read every message and time its arrival.
#   benches/stream.sh RATE_HZ DURATION_S [EMTSIM] [STREAM OPTIONS, e.g. --no-realtime]
# Prints the stream's JSON summary (send_lateness_ms: hand-over to the clients' queues against
# the schedule) and, per client, the messages received and the arrival jitter: arrival minus
# (first arrival + k/rate), after removing its mean, as RMS and max |.| in ms.
set -euo pipefail
rate=${1:-40}; dur=${2:-10}; bin=${3:-target/release/emtsim}; extra=(${4:-})
log=$(mktemp)
taskset -c 0 "$bin" stream --preset b --port 0 --rate-hz "$rate" --duration-s "$dur" "${extra[@]}" \
  2>"$log" >"$log.json" &
pid=$!
for _ in $(seq 100); do grep -q '127.0.0.1:' "$log" && break; sleep 0.05; done
port=$(sed -n 's/.*127\.0\.0\.1:\([0-9]*\),.*/\1/p' "$log")
client() {
  taskset -c 1 python3 - "$port" "$rate" <<'PY'
import socket, sys, time, struct, math
port, rate = int(sys.argv[1]), float(sys.argv[2])
s = socket.create_connection(("127.0.0.1", port)); s.settimeout(30)
buf = b""; times = []; stamps = []
while True:
    d = s.recv(65536)
    if not d: break
    now = time.perf_counter(); buf += d
    while len(buf) >= 106:
        stamps.append(struct.unpack(">Q", buf[34:42])[0] / 2**32); times.append(now); buf = buf[106:]
dev = [t - times[0] - (st - stamps[0]) for t, st in zip(times, stamps)]
m = sum(dev) / len(dev); dev = [d - m for d in dev]
print(f"client: {len(times)} messages, arrival jitter rms {1e3*math.sqrt(sum(d*d for d in dev)/len(dev)):.3f} ms, max {1e3*max(abs(d) for d in dev):.3f} ms")
PY
}
for _ in 1 2 3 4; do client & done
wait $pid || true
wait
cat "$log.json"
rm -f "$log" "$log.json"
