find_package(benchmark REQUIRED)
add_executable(drape_bench_dense dense_kernel.cpp)
target_link_libraries(drape_bench_dense PRIVATE drape_core benchmark::benchmark)
