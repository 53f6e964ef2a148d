#!/bin/sh
# Prints the directory of libgcc's double-precision routines for the
# Cortex-M4F (thumb/v7e-m+fp/hard), extracted as object files, for the
# firmware to link in place of compiler_builtins' generic Rust ones
# (embedded/build.rs reads it from MEMMAE_SOFTFLOAT). Prints nothing, and
# says why on stderr, when libgcc cannot be found or fetched: the
# firmware then keeps compiler_builtins' routines.
#
# Where libgcc comes from, in this order: $MEMMAE_LIBGCC (a libgcc.a);
# an installed arm-none-eabi-gcc; the Debian package gcc-arm-none-eabi,
# downloaded with `apt-get download` (no root needed, nothing installed)
# and only libgcc.a taken out of it, cached under embedded/target/.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
cache="$here/target/softfloat"
multilib="thumb/v7e-m+fp/hard"
# the members holding the AEABI double routines taken from libgcc: add
# and sub, mul, and the conversions. Division stays compiler_builtins'
# (libgcc's is a shift-and-subtract loop on v7-M, about 520 instructions a
# call: taking it made a flagged step 13 % dearer), and so do the
# comparisons (compiler_builtins' were cheaper in the replay).
members="_arm_addsubdf3.o _arm_muldivdf3.o _arm_fixdfsi.o _arm_fixunsdfsi.o _arm_truncdfsf2.o"

# a cache holds the members it was made with (an older list is remade)
if [ -f "$cache/ok" ] && [ "$(cat "$cache/ok")" = "$members" ]; then
    echo "$cache"
    exit 0
fi
lib=${MEMMAE_LIBGCC:-}
if [ -z "$lib" ] && command -v arm-none-eabi-gcc >/dev/null 2>&1; then
    lib=$(arm-none-eabi-gcc -mthumb -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -print-libgcc-file-name)
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fetch() {
    (cd "$tmp" && apt-get download -q gcc-arm-none-eabi >/dev/null 2>&1)
}
if [ -z "$lib" ] && command -v apt-get >/dev/null 2>&1 && command -v dpkg-deb >/dev/null 2>&1; then
    # a machine whose package lists were never fetched knows no candidate
    if ! fetch; then
        if [ "$(id -u)" = 0 ]; then
            apt-get update -q >/dev/null 2>&1 || true
        elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
            sudo apt-get update -q >/dev/null 2>&1 || true
        fi
        fetch || true
    fi
    if ls "$tmp"/gcc-arm-none-eabi_*.deb >/dev/null 2>&1; then
        deb=$(ls "$tmp"/gcc-arm-none-eabi_*.deb)
        dpkg-deb --fsys-tarfile "$deb" | (cd "$tmp" && tar -x --wildcards "*/$multilib/libgcc.a")
        lib=$(find "$tmp" -path "*/$multilib/libgcc.a" | head -n 1)
        rm -f "$deb"
    fi
fi
if [ -z "$lib" ] || [ ! -f "$lib" ]; then
    echo "softfloat: libgcc for $multilib not found (install gcc-arm-none-eabi, or set MEMMAE_LIBGCC); the firmware keeps compiler_builtins' routines" >&2
    exit 0
fi
ar=$(command -v llvm-ar || command -v ar || true)
if [ -z "$ar" ]; then
    echo "softfloat: neither llvm-ar nor ar is installed; the firmware keeps compiler_builtins' routines" >&2
    exit 0
fi
mkdir -p "$tmp/o"
# shellcheck disable=SC2086
if ! (cd "$tmp/o" && "$ar" x "$lib" $members) 2>/dev/null; then
    echo "softfloat: $lib does not hold the expected members ($members); the firmware keeps compiler_builtins' routines" >&2
    exit 0
fi
# mul and div share an object: its division is made local (left unused)
objcopy=$(command -v llvm-objcopy || command -v objcopy || true)
if [ -n "$objcopy" ]; then
    "$objcopy" --localize-symbol=__aeabi_ddiv --localize-symbol=__divdf3 "$tmp/o/_arm_muldivdf3.o"
else
    echo "softfloat: no objcopy to keep libgcc's division out; its multiplication is left out too" >&2
    rm -f "$tmp/o/_arm_muldivdf3.o"
fi
rm -rf "$cache"
mkdir -p "$cache"
cp "$tmp"/o/*.o "$cache"/
# which libgcc, for the firmware's report
strings -a "$lib" 2>/dev/null | grep -m 1 -o 'GCC: ([^)]*) [0-9.]*' >"$cache/version" || echo "libgcc" >"$cache/version"
echo "$members" >"$cache/ok"
echo "$cache"
