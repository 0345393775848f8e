cmake_minimum_required(VERSION 3.18...3.30)
project(suture_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
find_package(nanobind CONFIG REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(embree 3 REQUIRED)  # Debian's libembree-dev: the renderer's packet ray queries

# NOMINSIZE: the kernels at -O3, not nanobind's default -Os for its modules (the renderer's ray generation
# and shading 1.5x faster, the same bits: no option here lets the compiler reorder float arithmetic)
nanobind_add_module(_native NB_STATIC NOMINSIZE
  native/module.cpp
  native/bind_cages.cpp
  native/bind_cluster.cpp
  native/bind_core.cpp
  native/bind_io.cpp
  native/bind_render.cpp
  native/bind_seams.cpp
  native/gltf_load.cpp
  native/gltf_write.cpp
  native/accessor.cpp
  native/closings.cpp
  native/components.cpp
  native/coords.cpp
  native/cover.cpp
  native/dilate.cpp
  native/divergence.cpp
  native/embree_rays.cpp
  native/gaps.cpp
  native/hit_attributes.cpp
  native/probe.cpp
  native/raster.cpp
  native/raygen.cpp
  native/screen_cover.cpp
  native/sewing.cpp
  native/shade.cpp
  native/texel_path.cpp
  native/upsample.cpp
  native/weld.cpp)
find_package(Threads REQUIRED)
target_link_libraries(_native PRIVATE TinyGLTF::TinyGLTF embree Threads::Threads)
# -fno-math-errno: sqrt becomes one instruction instead of a libm call (no code reads errno)
target_compile_options(_native PRIVATE -Wall -Wextra -fno-math-errno)
install(TARGETS _native LIBRARY DESTINATION suture)
