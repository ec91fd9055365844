add_executable(storesep_bench_core bench_core.cpp)
target_link_libraries(storesep_bench_core PRIVATE storesep::core benchmark::benchmark)
target_compile_definitions(storesep_bench_core PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
