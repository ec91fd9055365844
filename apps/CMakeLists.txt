# The storesep command line: argument handling and wiring only.
# The sample deck is built into the program so that `storesep demo` needs no files.
set(STORESEP_SAMPLE_DECK ${CMAKE_SOURCE_DIR}/data/decks/finned_store_2000lb.toml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${STORESEP_SAMPLE_DECK})
file(READ ${STORESEP_SAMPLE_DECK} STORESEP_SAMPLE_DECK_TEXT)
configure_file(sample_decks.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/sample_decks.hpp @ONLY)

add_executable(storesep main.cpp commands.cpp rig_commands.cpp)
target_include_directories(storesep PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(storesep PRIVATE storesep::core storesep::flowfield CLI11::CLI11 fmt::fmt)
# The rig subcommands (rigd, captive, grid): apps/rig_commands.cpp.
target_link_libraries(storesep PRIVATE storesep::rig)
