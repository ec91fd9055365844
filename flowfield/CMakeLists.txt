# storesep::flowfield: grid sets (HDF5 and CSV), free-stream tables, interference
# coefficients, tabulated interference models, the flow-field aero source and the
# virtual tunnel's analytic flow fields. Depends on storesep::core only.
file(GLOB STORESEP_FLOWFIELD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(storesep_flowfield STATIC ${STORESEP_FLOWFIELD_SOURCES})
add_library(storesep::flowfield ALIAS storesep_flowfield)
target_include_directories(storesep_flowfield PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(storesep_flowfield
  PUBLIC storesep::core Eigen3::Eigen
  PRIVATE tomlplusplus::tomlplusplus fmt::fmt HDF5::HDF5)
target_precompile_headers(storesep_flowfield PRIVATE <Eigen/Core> <Eigen/Dense> <string> <vector> <map>)

# The program that made data/grids/*.h5 (docs/flowfield.md, "Regenerating data/").
add_executable(storesep_make_synthetic_data tools/make_synthetic_data.cpp)
target_link_libraries(storesep_make_synthetic_data PRIVATE storesep::flowfield fmt::fmt)
