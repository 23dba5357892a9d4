pybind11_add_module(_core
  main.cpp
  math.cpp
  motion.cpp
  rig.cpp
  dynamics.cpp
  io.cpp
  render.cpp
  avatar.cpp
  gaussian_avatar.cpp
  scene.cpp
  system.cpp
)
target_link_libraries(_core PRIVATE drape_core)
# OpenBLAS's symbols stay inside the module: Blender and NumPy bring BLAS libraries of their own.
target_link_options(_core PRIVATE -Wl,--exclude-libs,ALL)
# drape._image writes image files (OpenImageIO, slow to load): imported only when one is written.
pybind11_add_module(_image image.cpp)
target_link_libraries(_image PRIVATE drape_image)
target_link_options(_image PRIVATE -Wl,--exclude-libs,ALL)
# The module lands inside the Python package so `import drape` finds it from the source tree;
# builds for comparison (other -march values) put theirs elsewhere.
set(DRAPE_MODULE_DIR "${PROJECT_SOURCE_DIR}/python/drape" CACHE PATH "where drape._core is written")
set_target_properties(_core _image PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${DRAPE_MODULE_DIR})
