find_package(GTest REQUIRED)
add_executable(drape_tests
  test_so3.cpp
  test_bvh.cpp
  test_joint_groups.cpp
  test_pose_features.cpp
  test_rollout.cpp
  test_activations.cpp
  test_avatar_file.cpp
  test_rig.cpp
  test_splat.cpp
  test_image.cpp
  test_avatar_anchors.cpp
  test_avatar_nn.cpp
  test_parallel.cpp
  test_sh_rotation.cpp
  test_occluders.cpp
  test_depth_order.cpp
  test_buffer_pool.cpp
  test_simd.cpp
)
target_link_libraries(drape_tests PRIVATE drape_core drape_image GTest::gtest_main)
# Internal headers of the core, for tests of its inner stages.
target_include_directories(drape_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
target_link_libraries(drape_tests PRIVATE nlohmann_json::nlohmann_json PkgConfig::OpenImageIO)
target_compile_definitions(drape_tests PRIVATE DRAPE_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
include(GoogleTest)
gtest_discover_tests(drape_tests)
# The per-instruction-set kernel objects share no code with the rest of the library.
set(DRAPE_KERNEL_OBJECTS)
foreach(isa IN LISTS DRAPE_KERNEL_ISAS)
  list(APPEND DRAPE_KERNEL_OBJECTS "${isa}=$<JOIN:$<TARGET_OBJECTS:drape_kernels_${isa}>,$<COMMA>${isa}=>")
endforeach()
add_test(NAME KernelObjects.DefineNothingOutsideTheirNamespace
         COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_kernel_objects.py ${CMAKE_NM} ${CMAKE_READELF} ${DRAPE_KERNEL_OBJECTS})
