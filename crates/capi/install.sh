#!/usr/bin/env bash
# Installs libmca for C and C++ hosts into PREFIX (default /usr/local): lib/libmca.a and
# lib/libmca.so, include/mca.h, lib/pkgconfig/mca.pc and lib/cmake/mca/mcaConfig.cmake (with
# its version file), so that a host finds it with `pkg-config --cflags --libs mca` or CMake's
# `find_package(mca)` and links `mca::mca`; the Simulink S-function and the CarMaker sketch into
# share/mca/ (docs/fmu.md says how each host builds them).
#   bash crates/capi/install.sh [PREFIX]
set -euo pipefail
cd "$(dirname "$0")/../.."
prefix=$(realpath -m "${1:-/usr/local}")
cargo build --release -q -p mca-capi
lib=${CARGO_TARGET_DIR:-target}/release
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)
mkdir -p "$prefix/lib/pkgconfig" "$prefix/lib/cmake/mca" "$prefix/include"
install -m 644 "$lib/libmca.a" "$prefix/lib/"
install -m 755 "$lib/libmca.so" "$prefix/lib/"
install -m 644 crates/capi/include/mca.h "$prefix/include/"
mkdir -p "$prefix/share/mca/simulink" "$prefix/share/mca/carmaker"
install -m 644 crates/capi/hosts/simulink/mca_sfun.c "$prefix/share/mca/simulink/"
install -m 644 crates/capi/hosts/carmaker/mca_user.c "$prefix/share/mca/carmaker/"
sed -e "s|@PREFIX@|$prefix|g" -e "s|@VERSION@|$version|g" crates/capi/dist/mca.pc.in \
  > "$prefix/lib/pkgconfig/mca.pc"
sed -e "s|@VERSION@|$version|g" crates/capi/dist/mcaConfig.cmake.in \
  > "$prefix/lib/cmake/mca/mcaConfig.cmake"
sed -e "s|@VERSION@|$version|g" crates/capi/dist/mcaConfigVersion.cmake.in \
  > "$prefix/lib/cmake/mca/mcaConfigVersion.cmake"
echo "installed libmca $version into $prefix"
