# storesep::sweep: release-envelope studies (issue 9): study files, case runs
# on threads (MPI ranks are the caller's: apps/sweep_commands.cpp), the
# journal and the result file. Depends on storesep::core only; aero sources
# come from the caller's factory.
file(GLOB STORESEP_SWEEP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(storesep_sweep STATIC ${STORESEP_SWEEP_SOURCES})
add_library(storesep::sweep ALIAS storesep_sweep)
target_include_directories(storesep_sweep PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(storesep_sweep
  PUBLIC storesep::core Eigen3::Eigen
  PRIVATE tomlplusplus::tomlplusplus fmt::fmt HDF5::HDF5)
target_precompile_headers(storesep_sweep PRIVATE <Eigen/Core> <Eigen/Dense> <string> <vector> <map>)
