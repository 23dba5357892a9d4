add_library(drape_core STATIC
  src/math/so3.cpp
  src/motion/bvh.cpp
  src/motion/motion.cpp
  src/motion/joint_groups.cpp
  src/motion/rig.cpp
  src/motion/retarget.cpp
  src/dynamics/pose_features.cpp
  src/dynamics/latent_space.cpp
  src/dynamics/force_net.cpp
  src/dynamics/dense_kernel.cpp
  src/dynamics/rollout.cpp
  src/avatar/uv_anchors.cpp
  src/avatar/skinning.cpp
  src/avatar/pose_input.cpp
  src/avatar/model.cpp
  src/common/parallel.cpp
  src/common/isa.cpp
  src/common/buffer_pool.cpp
  src/avatar/nn.cpp
  src/avatar/decoder.cpp
  src/avatar/gaussian_avatar.cpp
  src/io/avatar_file.cpp
  src/io/glb.cpp
  src/io/animation_format.cpp
  src/io/rig_format.cpp
  src/io/rig_file.cpp
  src/io/file.cpp
  src/render/project.cpp
  src/render/tiles.cpp
  src/render/rasterize.cpp
  src/render/rasterize_backward.cpp
  src/render/project_backward.cpp
  src/render/render.cpp
  src/render/sh_rotation.cpp
  src/render/depth_order.cpp
  src/scene/occluders.cpp
)
# Kernels built once per instruction set and chosen at run time (drape/common/isa.hpp): each an
# object library of its own, so none of the core's flags (DRAPE_ARCH) reach it. Without
# -fno-trapping-math GCC leaves their masked loops scalar. The AVX-512 build's rows of 16 floats
# are one vector (GCC prefers 256-bit ones unless told). tests/cpp/check_kernel_objects.py
# holds them to defining nothing outside their own namespace.
set(DRAPE_KERNEL_ISAS portable)
set(DRAPE_KERNEL_FLAGS_portable "")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  list(APPEND DRAPE_KERNEL_ISAS avx2 avx512)
  set(DRAPE_KERNEL_FLAGS_portable -march=x86-64-v2)
  set(DRAPE_KERNEL_FLAGS_avx2 -march=x86-64-v3)
  set(DRAPE_KERNEL_FLAGS_avx512 -march=x86-64-v4 -mprefer-vector-width=512)
endif()
foreach(isa IN LISTS DRAPE_KERNEL_ISAS)
  add_library(drape_kernels_${isa} OBJECT src/render/blend_kernel.cpp src/render/project_kernel.cpp
              src/dynamics/dense_panels.cpp src/avatar/nn_kernels.cpp)
  target_include_directories(drape_kernels_${isa} PRIVATE include)
  target_compile_definitions(drape_kernels_${isa} PRIVATE DRAPE_KERNEL_NS=kernel_${isa})
  target_compile_options(drape_kernels_${isa} PRIVATE ${DRAPE_KERNEL_FLAGS_${isa}} -fno-trapping-math -Wall -Wextra
                         -Wno-maybe-uninitialized)  # GCC 12: false reports inside its AVX-512 headers
  set_target_properties(drape_kernels_${isa} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_sources(drape_core PRIVATE $<TARGET_OBJECTS:drape_kernels_${isa}>)
endforeach()
# The dense layers' AMX tiles (with AVX-512 around them), built on every x86-64.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_library(drape_kernels_amx OBJECT src/dynamics/dense_amx.cpp)
  target_include_directories(drape_kernels_amx PRIVATE include)
  target_compile_definitions(drape_kernels_amx PRIVATE DRAPE_KERNEL_NS=kernel_amx)
  target_compile_options(drape_kernels_amx PRIVATE -march=x86-64-v4 -mavx512bf16 -mamx-tile -mamx-bf16
                         -mprefer-vector-width=512 -fno-trapping-math -Wall -Wextra -Wno-maybe-uninitialized)
  set_target_properties(drape_kernels_amx PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_sources(drape_core PRIVATE $<TARGET_OBJECTS:drape_kernels_amx>)
  list(APPEND DRAPE_KERNEL_ISAS amx)
  target_compile_definitions(drape_core PRIVATE DRAPE_X86_KERNELS)
endif()
set(DRAPE_KERNEL_ISAS ${DRAPE_KERNEL_ISAS} PARENT_SCOPE)
target_include_directories(drape_core PUBLIC include)
# The decoder's matrix products run on Debian's OpenBLAS, which is built for every x86-64 and picks
# its kernels for the CPU at run time; linked statically, so the add-on's module carries it.
pkg_check_modules(OpenBLAS REQUIRED openblas)
find_library(DRAPE_OPENBLAS_STATIC NAMES libopenblas.a HINTS ${OpenBLAS_LIBRARY_DIRS} REQUIRED)
target_include_directories(drape_core PRIVATE ${OpenBLAS_INCLUDE_DIRS})
target_link_libraries(drape_core PRIVATE ${DRAPE_OPENBLAS_STATIC})
# Ray casting of the scene's meshes (occluders of a render in Blender): Debian's Embree 3, a shared
# library, as OpenImageIO is; the add-on runs where Debian's runtime packages are installed.
find_package(embree 3 REQUIRED)
target_link_libraries(drape_core PRIVATE embree)
target_link_libraries(drape_core PUBLIC Eigen3::Eigen Threads::Threads PRIVATE nlohmann_json::nlohmann_json)
# Image files, through OpenImageIO, in a library of their own: OpenImageIO brings some 260 shared
# libraries that take about 0.4 s to load, which only what writes images (drape._image) pays.
add_library(drape_image STATIC src/io/image.cpp)
target_link_libraries(drape_image PUBLIC drape_core PRIVATE PkgConfig::OpenImageIO)
target_compile_options(drape_image PRIVATE -Wall -Wextra -Wpedantic)
# GCC 12 reports false maybe-uninitialized warnings inside its AVX-512 headers (through Eigen, in
# DRAPE_ARCH=native builds on such machines).
target_compile_options(drape_core PRIVATE -Wall -Wextra -Wpedantic -Wno-maybe-uninitialized)
if(DRAPE_ARCH)
  target_compile_options(drape_core PUBLIC -march=${DRAPE_ARCH})
endif()
target_compile_definitions(drape_core PUBLIC EIGEN_NO_DEBUG DRAPE_VERSION="${PROJECT_VERSION}" DRAPE_BUILD_ARCH="${DRAPE_ARCH}")
