# The storesep command line: argument handling and wiring only.
# The inputs of `storesep demo` are built into the program so that it needs no
# files (apps/demo_inputs.hpp.in).
set(STORESEP_DEMO_FILES
  decks/finned_store_2000lb.toml decks/wing_pylon_field.toml flowfield/virtual_tunnel.toml
  rig/vt_demo.toml rig/vt_demo_free_air.toml rig/free_air_demo.toml rig/grid_demo.toml)
set(STORESEP_DEMO_ENTRIES "")
foreach(f IN LISTS STORESEP_DEMO_FILES)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/data/${f})
  file(READ ${CMAKE_SOURCE_DIR}/data/${f} text)
  string(APPEND STORESEP_DEMO_ENTRIES "    {\"${f}\", R\"STORESEP_FILE(${text})STORESEP_FILE\"},\n")
endforeach()
configure_file(demo_inputs.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/demo_inputs.hpp @ONLY)

add_executable(storesep main.cpp commands.cpp rig_commands.cpp)
target_include_directories(storesep PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(storesep PRIVATE storesep::core storesep::flowfield CLI11::CLI11 fmt::fmt)
# The rig subcommands (rigd, captive, grid): apps/rig_commands.cpp.
target_link_libraries(storesep PRIVATE storesep::rig)
# storesep fit, and fitted models as deck aero sources: apps/fit_commands.cpp, commands.cpp.
target_sources(storesep PRIVATE fit_commands.cpp)
target_link_libraries(storesep PRIVATE storesep::fitting)
# storesep extend, plot, demo: apps/extension_commands.cpp, demo_command.cpp.
target_sources(storesep PRIVATE extension_commands.cpp demo_command.cpp plan_grid_command.cpp)
target_link_libraries(storesep PRIVATE storesep::plot)
# storesep sweep (issue 9): apps/sweep_commands.cpp; OpenMPI across ranks.
find_package(MPI REQUIRED COMPONENTS CXX)
target_sources(storesep PRIVATE sweep_commands.cpp)
target_link_libraries(storesep PRIVATE storesep::sweep MPI::MPI_CXX)
