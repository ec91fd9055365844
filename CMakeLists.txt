cmake_minimum_required(VERSION 3.25)
project(storesep VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(STORESEP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(STORESEP_BUILD_BENCH "Build the Google Benchmark programs" ON)

if(STORESEP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Under ASan Eigen switches to its own aligned malloc (offset pointers)
  # unless told that malloc already aligns; Debian's libceres is built without
  # ASan and frees Eigen blocks with plain free(), so the two must agree
  # (glibc and ASan both return 16-byte aligned blocks on x86_64).
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)

# Dependencies (Debian 12 packages; see scripts/install-deps.sh and ../shared/BUILD-NOTES.md).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(tomlplusplus 3 REQUIRED)
find_package(fmt 9 CONFIG REQUIRED)
find_package(nlohmann_json 3.11 CONFIG REQUIRED)
set(HDF5_PREFER_PARALLEL OFF)
find_package(HDF5 REQUIRED COMPONENTS CXX)
find_package(SUNDIALS 6 REQUIRED COMPONENTS cvode nvecserial sunmatrixdense sunlinsoldense)
find_package(CLI11 2 CONFIG REQUIRED)
find_package(GTest 1.12 CONFIG REQUIRED)
if(STORESEP_BUILD_BENCH)
  find_package(benchmark 1.7 CONFIG REQUIRED)
endif()

# Build identification written into every trajectory record.
execute_process(COMMAND git describe --always --dirty --tags
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE STORESEP_GIT_DESCRIBE
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT STORESEP_GIT_DESCRIBE)
  set(STORESEP_GIT_DESCRIBE "unknown")
endif()
set(STORESEP_BUILD_VERSION "${PROJECT_VERSION}+${STORESEP_GIT_DESCRIBE}")

add_subdirectory(core)
add_subdirectory(flowfield)
add_subdirectory(fitting)
add_subdirectory(rig)
add_subdirectory(sweep)
add_subdirectory(plot)
add_subdirectory(apps)

enable_testing()
add_subdirectory(tests)
if(STORESEP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
