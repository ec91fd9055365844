# The storesep command line: argument handling and wiring only.
file(GLOB STORESEP_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(STORESEP_APP_SOURCES)
  add_executable(storesep ${STORESEP_APP_SOURCES})
  target_link_libraries(storesep PRIVATE storesep::core CLI11::CLI11 fmt::fmt)
endif()
