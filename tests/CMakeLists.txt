include(GoogleTest)

# A hung test fails after this many seconds instead of holding CI to its
# 90-min limit (the longest test takes ~20 s; sanitizer builds ~10x). Once a
# SWMR reader retried a killed writer's metadata for ~20 min
# (RecordHdf5Test.KillDuringAWriteLeavesAConsistentPrefix, heavy load).
set(STORESEP_TEST_TIMEOUT_S 600)

# One test program per library; each file under tests/<library>/ is one unit.
file(GLOB STORESEP_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*.cpp)
# Replaces operator new to count allocations (tests/support/allocation_counter.hpp).
set(STORESEP_ALLOCATION_COUNTER ${CMAKE_CURRENT_SOURCE_DIR}/support/allocation_counter.cpp)
add_executable(storesep_core_tests ${STORESEP_CORE_TESTS} ${STORESEP_ALLOCATION_COUNTER})
target_link_libraries(storesep_core_tests PRIVATE storesep::core GTest::gtest_main GTest::gmock fmt::fmt HDF5::HDF5)
target_include_directories(storesep_core_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(storesep_core_tests PRIVATE
  STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
target_precompile_headers(storesep_core_tests PRIVATE <gtest/gtest.h> <Eigen/Core> <Eigen/Dense>)
gtest_discover_tests(storesep_core_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S})

# storesep::sweep: study files, case generation, the safety judgment, the
# thread pool, journal and resume, the result file.
file(GLOB STORESEP_SWEEP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sweep/*.cpp)
add_executable(storesep_sweep_tests ${STORESEP_SWEEP_TESTS})
target_link_libraries(storesep_sweep_tests PRIVATE storesep::sweep storesep::core GTest::gtest_main GTest::gmock fmt::fmt HDF5::HDF5)
target_include_directories(storesep_sweep_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(storesep_sweep_tests PRIVATE
  STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
target_precompile_headers(storesep_sweep_tests PRIVATE <gtest/gtest.h> <Eigen/Core> <Eigen/Dense>)
gtest_discover_tests(storesep_sweep_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S})

# storesep::flowfield: grid sets, free-stream tables, interference models, analytic fields.
file(GLOB STORESEP_FLOWFIELD_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/flowfield/*.cpp)
add_executable(storesep_flowfield_tests ${STORESEP_FLOWFIELD_TESTS} ${STORESEP_ALLOCATION_COUNTER})
target_link_libraries(storesep_flowfield_tests PRIVATE storesep::flowfield storesep::core GTest::gtest_main GTest::gmock fmt::fmt HDF5::HDF5)
target_include_directories(storesep_flowfield_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(storesep_flowfield_tests PRIVATE
  STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
target_precompile_headers(storesep_flowfield_tests PRIVATE <gtest/gtest.h> <Eigen/Core> <Eigen/Dense>)
gtest_discover_tests(storesep_flowfield_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S})

# storesep::rig: CTS kinematics, reduction, protocol, virtual tunnel, closed loop, grid tests.
file(GLOB STORESEP_RIG_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rig/*.cpp)
add_executable(storesep_rig_tests ${STORESEP_RIG_TESTS})
target_link_libraries(storesep_rig_tests PRIVATE storesep::rig storesep::core GTest::gtest_main GTest::gmock fmt::fmt HDF5::HDF5)
target_include_directories(storesep_rig_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(storesep_rig_tests PRIVATE
  STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
target_precompile_headers(storesep_rig_tests PRIVATE <gtest/gtest.h> <Eigen/Core> <Eigen/Dense>)
gtest_discover_tests(storesep_rig_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S})

# End-to-end tests run the storesep program itself.
file(GLOB STORESEP_E2E_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/e2e/*.cpp)
if(STORESEP_E2E_TESTS AND TARGET storesep)
  add_executable(storesep_e2e_tests ${STORESEP_E2E_TESTS})
  target_link_libraries(storesep_e2e_tests PRIVATE storesep::core GTest::gtest_main fmt::fmt HDF5::HDF5)
  target_include_directories(storesep_e2e_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(storesep_e2e_tests PRIVATE
    STORESEP_EXE="$<TARGET_FILE:storesep>" STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
  add_dependencies(storesep_e2e_tests storesep)
  gtest_discover_tests(storesep_e2e_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S})
endif()

# The rig's end-to-end tests (tests/e2e/rig_*.cpp) read grid sets and rig records.
if(TARGET storesep_e2e_tests AND TARGET storesep::rig)
  target_link_libraries(storesep_e2e_tests PRIVATE storesep::rig)
endif()

# storesep::fitting: fitted interference models (issue 6).
file(GLOB STORESEP_FITTING_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fitting/*.cpp)
add_executable(storesep_fitting_tests ${STORESEP_FITTING_TESTS})
target_link_libraries(storesep_fitting_tests PRIVATE storesep::fitting storesep::flowfield storesep::core Ceres::ceres GTest::gtest_main GTest::gmock fmt::fmt HDF5::HDF5)
target_include_directories(storesep_fitting_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(storesep_fitting_tests PRIVATE
  STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
target_precompile_headers(storesep_fitting_tests PRIVATE <gtest/gtest.h> <Eigen/Core> <Eigen/Dense>)
# One ctest entry for the whole program (not one per test): its tests share
# the expensive fits through a static cache within the process, which
# gtest_discover_tests's process per test would repeat (~3 min).
add_test(NAME storesep_fitting_tests COMMAND storesep_fitting_tests)
set_tests_properties(storesep_fitting_tests PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S})

# storesep sweep under mpirun (issue 9): tests/e2e/sweep_cli_test.cpp launches
# MPIEXEC_EXECUTABLE and reads journals and result files back (storesep::sweep).
if(TARGET storesep_e2e_tests)
  target_link_libraries(storesep_e2e_tests PRIVATE storesep::sweep)
  find_package(MPI REQUIRED COMPONENTS CXX)
  target_compile_definitions(storesep_e2e_tests PRIVATE STORESEP_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()

# Extension of foreshortened trajectories (issue 8): fitting/extension.hpp.
file(GLOB STORESEP_EXTENSION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/extension/*.cpp)
add_executable(storesep_extension_tests ${STORESEP_EXTENSION_TESTS})
target_link_libraries(storesep_extension_tests PRIVATE storesep::fitting storesep::rig storesep::flowfield storesep::core GTest::gtest_main GTest::gmock fmt::fmt HDF5::HDF5)
target_include_directories(storesep_extension_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(storesep_extension_tests PRIVATE STORESEP_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
gtest_discover_tests(storesep_extension_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S})

# Fuzz harnesses (issue 18; docs/hardening.md): `make test` replays each
# corpus with the harness built as a plain program; `make fuzz` builds them
# with clang's libFuzzer, ASan and UBSan (STORESEP_FUZZ) and runs each.
set(STORESEP_FUZZ_TARGETS deck study protocol grid_csv record_h5 grid_h5 model_h5 sweep_h5 h5_edit)
set(STORESEP_FUZZ_LIBS_deck storesep::core)
set(STORESEP_FUZZ_LIBS_study storesep::sweep storesep::core)
set(STORESEP_FUZZ_LIBS_protocol storesep::rig storesep::core)
set(STORESEP_FUZZ_LIBS_grid_csv storesep::flowfield storesep::core)
# The HDF5 readers: one source, its reader chosen at compile time; h5_edit
# edits the seeds in fuzz/seeds through HDF5 and reads them with all four.
set(STORESEP_FUZZ_HDF5_LIBS storesep::sweep storesep::fitting storesep::flowfield storesep::core HDF5::HDF5)
foreach(name record_h5 grid_h5 model_h5 sweep_h5 h5_edit)
  set(STORESEP_FUZZ_LIBS_${name} ${STORESEP_FUZZ_HDF5_LIBS})
endforeach()
set(STORESEP_FUZZ_READER_record_h5 ReadRecord)
set(STORESEP_FUZZ_READER_grid_h5 ReadGrid)
set(STORESEP_FUZZ_READER_model_h5 ReadModel)
set(STORESEP_FUZZ_READER_sweep_h5 ReadSweepResult)
foreach(name IN LISTS STORESEP_FUZZ_TARGETS)
  if(DEFINED STORESEP_FUZZ_READER_${name})
    set(source fuzz/fuzz_hdf5_bytes.cpp)
  else()
    set(source fuzz/fuzz_${name}.cpp)
  endif()
  if(STORESEP_FUZZ)
    add_executable(storesep_fuzz_${name} ${source})
    target_link_options(storesep_fuzz_${name} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(storesep_fuzz_${name} ${source} fuzz/replay_main.cpp)
    if(DEFINED STORESEP_FUZZ_READER_${name})
      # The bit-flip measurement of docs/hardening.md (not a test).
      add_executable(storesep_bitflip_${name} ${source} fuzz/bitflip_main.cpp)
      target_link_libraries(storesep_bitflip_${name} PRIVATE ${STORESEP_FUZZ_LIBS_${name}})
      target_compile_definitions(storesep_bitflip_${name} PRIVATE
        STORESEP_FUZZ_READER=${STORESEP_FUZZ_READER_${name}})
    endif()
    # The corpus and every finding kept as a regression input.
    set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${name})
    if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/crashes/${name})
      list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/crashes/${name})
    endif()
    add_test(NAME FuzzCorpus.${name}
             COMMAND storesep_fuzz_${name} ${inputs}
             WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/data/studies)
    # Under the sanitizer presets: libhdf5's own leaks ignored, as `make fuzz` does.
    set_tests_properties(FuzzCorpus.${name} PROPERTIES TIMEOUT ${STORESEP_TEST_TIMEOUT_S}
      ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/fuzz/lsan.supp")
  endif()
  target_link_libraries(storesep_fuzz_${name} PRIVATE ${STORESEP_FUZZ_LIBS_${name}})
  if(DEFINED STORESEP_FUZZ_READER_${name})
    target_compile_definitions(storesep_fuzz_${name} PRIVATE
      STORESEP_FUZZ_READER=${STORESEP_FUZZ_READER_${name}})
  endif()
endforeach()
target_compile_definitions(storesep_fuzz_h5_edit PRIVATE
  STORESEP_FUZZ_SEED_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fuzz/seeds")
