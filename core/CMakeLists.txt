# storesep::core: equations of motion, integrators, modules, atmosphere, frames,
# decks and trajectory records. Knows nothing of rigs, grid files or Ceres.
file(GLOB STORESEP_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(storesep_core STATIC ${STORESEP_CORE_SOURCES})
add_library(storesep::core ALIAS storesep_core)
target_include_directories(storesep_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(storesep_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE tomlplusplus::tomlplusplus fmt::fmt HDF5::HDF5
          SUNDIALS::cvode SUNDIALS::nvecserial SUNDIALS::sunmatrixdense SUNDIALS::sunlinsoldense)
target_compile_definitions(storesep_core PRIVATE STORESEP_BUILD_VERSION="${STORESEP_BUILD_VERSION}")
target_precompile_headers(storesep_core PRIVATE <Eigen/Core> <Eigen/Dense> <string> <vector> <map>)
