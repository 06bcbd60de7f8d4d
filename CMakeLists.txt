cmake_minimum_required(VERSION 3.20)
project(tethersim VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Anti-impact tension control of a space-tethered combination: simulator and Monte Carlo campaigns")
include(GNUInstallDirs)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TETHERSIM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TETHERSIM_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(TETHERSIM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TETHERSIM_MPI "Campaigns over MPI ranks (mpirun -np R tethersim sweep); needs Open MPI" OFF)

# Every dependency comes from Debian's packages; nothing is downloaded.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
# The run file deflates its chunks itself (HDF5's direct chunk write).
find_package(ZLIB REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_path(KLU_INCLUDE_DIR klu.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(KLU_LIBRARY klu REQUIRED)
find_path(RANDOM123_INCLUDE_DIR Random123/philox.h REQUIRED)

# Debian's shared libhdf5 links libcurl and its TLS and Kerberos stack (for
# the S3 driver): 35 of the 49 libraries the binary would load, most of its
# 27 ms start-up. The static archive of the same package needs only libsz and
# libz. Everything that calls HDF5 links TETHERSIM_HDF5_LIBRARIES, so one
# process never holds two copies of the library.
option(TETHERSIM_STATIC_HDF5 "Link HDF5 from its static archive when the package ships one" ON)
set(TETHERSIM_HDF5_LIBRARIES ${HDF5_C_LIBRARIES})
if(TETHERSIM_STATIC_HDF5 AND NOT TETHERSIM_SANITIZE)
  list(GET HDF5_C_LIBRARIES 0 _hdf5_first)
  get_filename_component(_hdf5_dir "${_hdf5_first}" DIRECTORY)
  find_library(HDF5_STATIC_ARCHIVE NAMES libhdf5.a PATHS "${_hdf5_dir}" NO_DEFAULT_PATH)
  find_library(SZ_LIBRARY sz)
  find_library(Z_LIBRARY z)
  if(HDF5_STATIC_ARCHIVE AND SZ_LIBRARY AND Z_LIBRARY)
    set(TETHERSIM_HDF5_LIBRARIES ${HDF5_STATIC_ARCHIVE} ${SZ_LIBRARY} ${Z_LIBRARY} ${CMAKE_DL_LIBS} m)
    message(STATUS "tethersim: HDF5 linked statically from ${HDF5_STATIC_ARCHIVE}")
  endif()
endif()

# Which HDF5 a target that links tethersim_core gets: the static archive
# above, or (property TETHERSIM_SHARED_HDF5, for the Python module: the
# archive is not position-independent) the shared library.
add_library(tethersim_hdf5_static INTERFACE)
target_link_libraries(tethersim_hdf5_static INTERFACE ${TETHERSIM_HDF5_LIBRARIES})
set_target_properties(tethersim_hdf5_static PROPERTIES EXPORT_NAME hdf5)
add_library(tethersim_hdf5_shared INTERFACE)
target_link_libraries(tethersim_hdf5_shared INTERFACE ${HDF5_C_LIBRARIES})

if(TETHERSIM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# The version with the commit that built it, written at every build
# (cmake/tethersim_version.cmake); only src/version.cpp depends on it.
set(TETHERSIM_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_target(tethersim_version_header
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}
          -DOUTPUT=${TETHERSIM_GENERATED_DIR}/tethersim_build_version.hpp -DRELEASE=${PROJECT_VERSION}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/tethersim_version.cmake
  BYPRODUCTS ${TETHERSIM_GENERATED_DIR}/tethersim_build_version.hpp
  COMMENT "tethersim version from git"
  VERBATIM)

# The plant's parts (src/model/parts.hpp) and the control laws
# (include/tethersim/control/law.hpp) are one file each: the model's and the
# control's sources are their directories'.
file(GLOB TETHERSIM_MODEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/model/*.cpp)
file(GLOB TETHERSIM_CONTROL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/control/*.cpp)
add_library(tethersim_core
  src/text.cpp
  src/version.cpp
  ${TETHERSIM_CONTROL_SOURCES}
  ${TETHERSIM_MODEL_SOURCES}
  src/numerics/ida_integrator.cpp
  src/numerics/simulation.cpp
  src/numerics/run_metrics.cpp
  src/numerics/time_series.cpp
  src/numerics/hold_response.cpp
  src/numerics/serial_vector_ops.cpp
  src/analysis/linearize.cpp
  src/analysis/sampled_loop.cpp
  src/analysis/sobol.cpp
  src/analysis/statistics.cpp
  src/analysis/subset.cpp
  src/io/case_reader.cpp
  src/io/case_schema.cpp
  src/io/strict_toml.cpp
  src/io/hdf5_io.cpp
  src/io/linearize_report.cpp
  src/io/run_writer.cpp
  src/io/summary.cpp
  src/io/metric_table.cpp
  src/io/report.cpp
  src/io/xdmf.cpp
  src/campaign/campaign.cpp
  src/campaign/campaign_sweep.cpp
  src/campaign/campaign_keys.cpp
  src/campaign/checkpoint.cpp
  src/campaign/loss.cpp
  src/campaign/mpi_sweep.cpp
  src/campaign/performance.cpp
  src/campaign/rerun.cpp
  src/campaign/subset_sweep.cpp
  src/campaign/worst.cpp
)
add_dependencies(tethersim_core tethersim_version_header)
# The worst-case search's bounded local optimiser (Debian: libnlopt-cxx-dev).
find_package(NLopt CONFIG REQUIRED)
if(TARGET NLopt::nlopt)
  set(TETHERSIM_NLOPT NLopt::nlopt)
else()
  set(TETHERSIM_NLOPT NLopt::nlopt_cxx)
endif()
# Bit-for-bit the library's vector arithmetic: no fused multiply-add; -O3 so
# the loops are vectorised with run-time alias checks (z may be x or y).
set_source_files_properties(src/numerics/serial_vector_ops.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-O3")
set_target_properties(tethersim_core PROPERTIES EXPORT_NAME core POSITION_INDEPENDENT_CODE ON)
target_include_directories(tethersim_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                          PRIVATE ${TETHERSIM_GENERATED_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/src ${KLU_INCLUDE_DIR} ${HDF5_C_INCLUDE_DIRS} ${RANDOM123_INCLUDE_DIR})
target_compile_definitions(tethersim_core PUBLIC TETHERSIM_VERSION="${PROJECT_VERSION}")
target_compile_options(tethersim_core PRIVATE -Wall -Wextra -Wpedantic)
target_link_libraries(tethersim_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus OpenMP::OpenMP_CXX
  PRIVATE SUNDIALS::ida SUNDIALS::sunlinsolklu SUNDIALS::sunmatrixsparse SUNDIALS::nvecserial ${TETHERSIM_NLOPT}
          ${KLU_LIBRARY} ZLIB::ZLIB
          $<BUILD_INTERFACE:$<IF:$<BOOL:$<TARGET_PROPERTY:TETHERSIM_SHARED_HDF5>>,tethersim_hdf5_shared,tethersim_hdf5_static>>
          $<INSTALL_INTERFACE:tethersim::hdf5>)
if(TETHERSIM_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
  target_link_libraries(tethersim_core PUBLIC MPI::MPI_CXX)
  target_compile_definitions(tethersim_core PRIVATE TETHERSIM_HAVE_MPI=1)
  message(STATUS "tethersim: MPI campaigns on (${MPI_CXX_LIBRARY_VERSION_STRING})")
endif()

add_executable(tethersim src/main.cpp)
target_link_libraries(tethersim PRIVATE tethersim_core CLI11::CLI11)
target_compile_options(tethersim PRIVATE -Wall -Wextra -Wpedantic)

# libFuzzer targets on the input parsers (clang only): tests/fuzz.
option(TETHERSIM_FUZZ "Build the libFuzzer targets (needs clang with libclang-rt)" OFF)
if(TETHERSIM_FUZZ)
  # The reader checks a case with its control law and its body's principal
  # frame: the control sources (the directory's) and the rotations.
  set(TETHERSIM_READER_SOURCES src/io/case_reader.cpp src/io/case_schema.cpp src/io/strict_toml.cpp src/text.cpp
      src/model/rotation.cpp ${TETHERSIM_CONTROL_SOURCES})
  add_executable(case_parser_fuzz tests/fuzz/case_parser_fuzz.cpp ${TETHERSIM_READER_SOURCES})
  target_include_directories(case_parser_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src
                             ${RANDOM123_INCLUDE_DIR})
  target_link_libraries(case_parser_fuzz PRIVATE Eigen3::Eigen tomlplusplus::tomlplusplus)
  target_compile_options(case_parser_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
  target_link_options(case_parser_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  add_executable(campaign_parser_fuzz tests/fuzz/campaign_parser_fuzz.cpp src/campaign/campaign.cpp src/campaign/campaign_keys.cpp src/campaign/loss.cpp
                                      src/analysis/sobol.cpp src/analysis/statistics.cpp src/io/metric_table.cpp
                                      ${TETHERSIM_READER_SOURCES})
  target_include_directories(campaign_parser_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src ${RANDOM123_INCLUDE_DIR})
  target_compile_definitions(campaign_parser_fuzz PRIVATE TETHERSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             TETHERSIM_VERSION="${PROJECT_VERSION}")
  target_link_libraries(campaign_parser_fuzz PRIVATE Eigen3::Eigen tomlplusplus::tomlplusplus)
  target_compile_options(campaign_parser_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
  target_link_options(campaign_parser_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  # The checkpoint journal's reader on its own.
  add_executable(checkpoint_fuzz tests/fuzz/checkpoint_fuzz.cpp src/campaign/checkpoint.cpp src/campaign/campaign.cpp src/campaign/campaign_keys.cpp
                                 src/campaign/loss.cpp src/analysis/sobol.cpp src/analysis/statistics.cpp src/io/metric_table.cpp
                                 ${TETHERSIM_READER_SOURCES})
  target_include_directories(checkpoint_fuzz PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src ${RANDOM123_INCLUDE_DIR})
  target_compile_definitions(checkpoint_fuzz PRIVATE TETHERSIM_VERSION="${PROJECT_VERSION}")
  target_link_libraries(checkpoint_fuzz PRIVATE Eigen3::Eigen tomlplusplus::tomlplusplus ZLIB::ZLIB)
  target_compile_options(checkpoint_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
  target_link_options(checkpoint_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
  # Merging edited shards: the whole library, instrumented for coverage in
  # this build (its memory errors are the sanitizer suite's: scripts/test-sanitizers.sh
  # merges edited shards under AddressSanitizer).
  target_compile_options(tethersim_core PRIVATE -fsanitize=fuzzer-no-link)
  add_executable(shard_fuzz tests/fuzz/shard_fuzz.cpp)
  target_include_directories(shard_fuzz PRIVATE ${HDF5_C_INCLUDE_DIRS})
  target_compile_definitions(shard_fuzz PRIVATE TETHERSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(shard_fuzz PRIVATE tethersim_core ${TETHERSIM_HDF5_LIBRARIES})
  target_compile_options(shard_fuzz PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
  target_link_options(shard_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
endif()

# The Python module `tethersim` (pybind11, for /usr/bin/python3) when pybind11 is found.
option(TETHERSIM_PYTHON "Build the Python module (needs pybind11-dev)" ON)
if(TETHERSIM_PYTHON AND NOT TETHERSIM_SANITIZE)
  set(PYBIND11_FINDPYTHON ON)
  # Debian's interpreter, the one python3-h5py and numpy are installed for.
  if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python for the module")
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG QUIET)
  if(pybind11_FOUND AND Python3_FOUND)
    pybind11_add_module(tethersim_python MODULE python/tethersim_module.cpp)
    set_target_properties(tethersim_python PROPERTIES OUTPUT_NAME tethersim LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/python)
    set_target_properties(tethersim_python PROPERTIES TETHERSIM_SHARED_HDF5 ON)
    target_link_libraries(tethersim_python PRIVATE tethersim_core)
    message(STATUS "tethersim: Python module for ${Python3_EXECUTABLE}")
    # Where Debian's /usr/bin/python3 looks, below the install prefix.
    set(TETHERSIM_PYTHON_DIR lib/python3/dist-packages CACHE STRING "Python module directory below the prefix")
    install(TARGETS tethersim_python LIBRARY DESTINATION ${TETHERSIM_PYTHON_DIR})
    install(FILES python/tethersim.pyi DESTINATION ${TETHERSIM_PYTHON_DIR})
  else()
    message(STATUS "tethersim: no pybind11, no Python module")
  endif()
endif()

include(cmake/install.cmake)

if(TETHERSIM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TETHERSIM_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()

