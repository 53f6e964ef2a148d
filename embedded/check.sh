#!/bin/sh
# `make embedded`: runs the firmware's replay on QEMU's Cortex-M4F board,
# the same replay on the host, and compares their event lines and checksums
# bit for bit; then prints the target's per-step cost and the sizes of the
# MEMMAE-only image. Writes everything under out/embedded/.
# `embedded/check.sh f32-filters` does the same for the single-precision
# banks (both sides built with that feature), under out/embedded-f32-filters/.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
features=${1:-}
out="$root/out/embedded${features:+-$features}"
elf="$here/target/thumbv7em-none-eabihf/release"
mkdir -p "$out"

if ! command -v qemu-system-arm >/dev/null 2>&1; then
    echo "embedded: qemu-system-arm is missing; installing it with apt-get" >&2
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q qemu-system-arm >/dev/null 2>&1 ||
            { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q qemu-system-arm >/dev/null; } || true
    elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
        sudo apt-get install -y -q qemu-system-arm >/dev/null 2>&1 ||
            { sudo apt-get update -q >/dev/null 2>&1 && sudo apt-get install -y -q qemu-system-arm >/dev/null; } || true
    fi
    if ! command -v qemu-system-arm >/dev/null 2>&1; then
        echo "embedded: qemu-system-arm could not be installed; run: sudo apt-get install qemu-system-arm" >&2
        exit 1
    fi
fi

# libgcc's double routines where they can be had (see softfloat.sh)
soft=$("$here/softfloat.sh" || true)
(cd "$here" && MEMMAE_SOFTFLOAT="$soft" cargo build --release --locked --quiet ${features:+--features "$features"})
timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
    -semihosting-config enable=on,target=native -icount shift=0 \
    -kernel "$elf/replay" >"$out/target.txt" ||
    { echo "embedded: the firmware failed on QEMU:" >&2; cat "$out/target.txt" >&2; exit 1; }
(cd "$root" && cargo run --release --locked --quiet --example replay ${features:+--features "$features"}) >"$out/host.txt"
grep -E '^(replay|event|steps|checksum) ' "$out/target.txt" >"$out/target-replay.txt"
if ! cmp -s "$out/target-replay.txt" "$out/host.txt"; then
    echo "embedded: the Cortex-M4F and the host differ:" >&2
    diff "$out/host.txt" "$out/target-replay.txt" >&2 || true
    exit 1
fi
events=$(grep -c '^event ' "$out/host.txt")
sums=$(grep '^checksum ' "$out/host.txt" | cut -d' ' -f2 | tr '\n' ' ')
echo "embedded: Cortex-M4F (QEMU mps2-an386) and host agree bit for bit: $events events, checksums $sums"
grep -E '^(cost|memory|calibration) ' "$out/target.txt" | sed 's/^/embedded: /'

# flash and RAM of the MEMMAE-only image, from its section headers
readelf -S -W "$elf/minimal" | python3 -c '
import re, sys
size = {}
for line in sys.stdin:
    m = re.match(r"\s*\[\s*\d+\]\s+(\S+)\s+\S+\s+\S+\s+\S+\s+([0-9a-f]+)", line)
    if m:
        size[m.group(1)] = int(m.group(2), 16)
flash = sum(size.get(s, 0) for s in (".vector_table", ".text", ".rodata", ".data"))
ram = sum(size.get(s, 0) for s in (".data", ".bss", ".uninit"))
print(f"embedded: MEMMAE-only image (opt-level s): flash {flash} bytes ({flash / 1024:.1f} KiB), static RAM {ram} bytes")
' | tee "$out/size.txt"
