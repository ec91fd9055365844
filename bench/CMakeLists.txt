add_executable(storesep_bench_core bench_core.cpp)
target_link_libraries(storesep_bench_core PRIVATE storesep::core benchmark::benchmark)
target_compile_definitions(storesep_bench_core PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")

add_executable(storesep_bench_flowfield bench_flowfield.cpp)
target_link_libraries(storesep_bench_flowfield PRIVATE storesep::flowfield storesep::core benchmark::benchmark)
target_compile_definitions(storesep_bench_flowfield PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")

# Adams-Moulton against CVODE-Adams and CVODE-BDF at equal final accuracy (issue 4).
add_executable(storesep_bench_cvode bench_cvode.cpp)
target_link_libraries(storesep_bench_cvode PRIVATE storesep::core benchmark::benchmark)
target_compile_definitions(storesep_bench_cvode PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")

# Fitted interference models (issue 6): fit time for 10,000 points, one evaluation.
add_executable(storesep_bench_fitting bench_fitting.cpp)
target_link_libraries(storesep_bench_fitting PRIVATE storesep::fitting storesep::flowfield storesep::core benchmark::benchmark)
target_compile_definitions(storesep_bench_fitting PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")

# Sweeps (issue 9): trajectories per second per core, 1 -> 2 threads, integrator overhead.
add_executable(storesep_bench_sweep bench_sweep.cpp)
target_link_libraries(storesep_bench_sweep PRIVATE storesep::sweep storesep::fitting storesep::flowfield storesep::core benchmark::benchmark)
target_compile_definitions(storesep_bench_sweep PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")

# Integrator overhead as callgrind instruction counts (scripts/integrator-overhead.sh).
add_executable(storesep_integrator_overhead integrator_overhead.cpp)
target_link_libraries(storesep_integrator_overhead PRIVATE storesep::flowfield storesep::core)
target_compile_definitions(storesep_integrator_overhead PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
