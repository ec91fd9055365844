add_executable(storesep_bench_core bench_core.cpp)
target_link_libraries(storesep_bench_core PRIVATE storesep::core benchmark::benchmark)
