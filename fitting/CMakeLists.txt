# storesep::fitting: interference flow-field models fitted to grid data
# (issue 6). Ceres is included in fit.cpp only (compile time).
find_package(Ceres 2.1 REQUIRED)
find_package(NLopt 2.7 CONFIG REQUIRED PATHS /usr/lib/x86_64-linux-gnu/cmake/nlopt_cxx NO_DEFAULT_PATH)
# The GradientChecker test (tests/fitting) includes Ceres too.
set_target_properties(Ceres::ceres PROPERTIES IMPORTED_GLOBAL TRUE)
file(GLOB STORESEP_FITTING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(storesep_fitting STATIC ${STORESEP_FITTING_SOURCES})
add_library(storesep::fitting ALIAS storesep_fitting)
target_include_directories(storesep_fitting PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(storesep_fitting
  PUBLIC storesep::flowfield storesep::core Eigen3::Eigen
  PRIVATE Ceres::ceres NLopt::nlopt_cxx fmt::fmt HDF5::HDF5)
