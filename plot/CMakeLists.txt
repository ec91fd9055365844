# storesep::plot: SVG figures of trajectory records (issue 8, `storesep plot`)
# and of a sweep result's envelope (storesep::sweep's result file).
add_library(storesep_plot STATIC src/svg.cpp)
add_library(storesep::plot ALIAS storesep_plot)
target_include_directories(storesep_plot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(storesep_plot PUBLIC storesep::core storesep::sweep PRIVATE fmt::fmt)
