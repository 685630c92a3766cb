#!/usr/bin/env bash
# On the CPU machine: puts the qbvh16 program (built with CUDA), the shared libraries it needs
# from Debian's packages, and the CGAL meshes of the GPU checks into gpu-tools/ (git-ignored),
# to be carried to the GPU machine, which has CUDA but none of those packages and no registry.
set -euo pipefail
cd "$(dirname "$0")/../.."
QBVH16_CMAKE_ARGS="-DQBVH16_CUDA=ON" scripts/build.sh
rm -rf gpu-tools && mkdir -p gpu-tools/bin gpu-tools/lib gpu-tools/data
cp build/cli/qbvh16 gpu-tools/bin/
# Every library the program loads, except the C library and the compiler's own runtime, which
# the GPU machine has in newer versions.
ldd build/cli/qbvh16 | awk '/=> \// {print $3}' | while read -r lib; do
  case "$(basename "$lib")" in
    libc.so*|libm.so*|libpthread.so*|libdl.so*|librt.so*|ld-linux*|libstdc++.so*|libgcc_s.so*) ;;
    *) cp -L "$lib" gpu-tools/lib/ ;;
  esac
done
for m in armadillo bunny00 refined_elephant fandisk_large ChineseDragon-10kv; do cp "build/cgal-data/data/meshes/$m.off" gpu-tools/data/; done
# A multi-material glTF for the GPU's material reads (hit_material through ClusterMaterials):
# blobby-shuffled cut into faces, nearly every cluster a palette; 24 materials, so a palette's
# materials are 5 bits wide and some straddle two words.
/usr/bin/python3 bench/multi_material_gltf.py build/cgal-data/data/meshes/blobby-shuffled.off \
  gpu-tools/data/blobby-shuffled-m24.gltf --materials 24
du -sh gpu-tools
