# storesep::rig: CTS kinematics (Vol. II App. K), balance data reduction and
# sting deflections (App. B), limits and safety, the closed loop (Fig. 8), grid
# tests (Section 4), the rig protocol v1 client and server (DESIGN.md section 7)
# and the virtual tunnel. Depends on storesep::core and storesep::flowfield only.
file(GLOB STORESEP_RIG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(storesep_rig STATIC ${STORESEP_RIG_SOURCES})
add_library(storesep::rig ALIAS storesep_rig)
target_include_directories(storesep_rig PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(storesep_rig
  PUBLIC storesep::core storesep::flowfield Eigen3::Eigen
  PRIVATE tomlplusplus::tomlplusplus fmt::fmt HDF5::HDF5)
target_precompile_headers(storesep_rig PRIVATE <Eigen/Core> <Eigen/Dense> <string> <vector> <map>)
