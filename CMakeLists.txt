cmake_minimum_required(VERSION 3.25)
project(pvm VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# x86-64-v3 = AVX2 + FMA: every machine this project targets has it. PVM_NATIVE=ON tunes for the build host.
option(PVM_NATIVE "Compile for the build machine's CPU (-march=native)" OFF)
# Fixed rounding: no FMA contraction, so fused and unfused kernels give the same bits.
add_compile_options(-Wall -Wextra -ffp-contract=off)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  if(PVM_NATIVE)
    add_compile_options(-march=native)
  else()
    add_compile_options(-march=x86-64-v3)
  endif()
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG")

find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio video tracking)
find_package(CLI11 CONFIG REQUIRED)
find_package(fmt REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)

# One static library per area (DESIGN.md layers); data flows spec -> topology -> unit -> network -> train.
function(pvm_area name)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${name}/*.cpp)
  add_library(pvm_${name} STATIC ${srcs})
  target_include_directories(pvm_${name} PUBLIC ${CMAKE_SOURCE_DIR}/include ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(pvm_${name} PUBLIC ${ARGN})
endfunction()

pvm_area(spec nlohmann_json::nlohmann_json fmt::fmt)
# The git description goes into one generated source (pvm::git_version()), rewritten at every build
# when it changes (a new commit, an edit: cmake/git_version.cmake), so that it recompiles that file
# only, not everything that includes a pvm header.
set(PVM_GIT_VERSION_CPP ${CMAKE_BINARY_DIR}/generated/git_version.cpp)
set(PVM_GIT_VERSION_ARGS -DSRC=${CMAKE_SOURCE_DIR}/cmake/git_version.cpp.in -DDST=${PVM_GIT_VERSION_CPP}
    -DDIR=${CMAKE_SOURCE_DIR} -P ${CMAKE_SOURCE_DIR}/cmake/git_version.cmake)
execute_process(COMMAND ${CMAKE_COMMAND} ${PVM_GIT_VERSION_ARGS})
add_custom_target(pvm_git_version COMMAND ${CMAKE_COMMAND} ${PVM_GIT_VERSION_ARGS}
                  BYPRODUCTS ${PVM_GIT_VERSION_CPP} COMMENT "git description for pvm --version" VERBATIM)
target_sources(pvm_spec PRIVATE ${PVM_GIT_VERSION_CPP})
add_dependencies(pvm_spec pvm_git_version)
target_compile_definitions(pvm_spec PUBLIC PVM_VERSION="${PROJECT_VERSION}")
pvm_area(topology pvm_spec)
pvm_area(unit pvm_topology)
# Lets the per-output loops (activations, deltas) vectorise with selects; no result changes (the
# default floating-point environment never traps). See activation_derivative in unit_math.h.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/unit/unit_math.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
pvm_area(network pvm_unit Threads::Threads PkgConfig::XXHASH)
# Speed against the memory roofline (streams, step runs, bytes, resident memory): the network alone, so
# that bench/ programs are processes that hold nothing but the network (their peak RSS is the model's).
pvm_area(speed pvm_network)
pvm_area(io pvm_network ${OpenCV_LIBS} PkgConfig::LIBZIP)
target_include_directories(pvm_io PUBLIC ${OpenCV_INCLUDE_DIRS})
pvm_area(track pvm_io)
pvm_area(bench pvm_track pvm_speed)
pvm_area(train pvm_bench)

file(GLOB app_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/apps/pvm/*.cpp)
add_executable(pvm ${app_srcs})
target_link_libraries(pvm PRIVATE pvm_train)
if(TARGET CLI11::CLI11)
  target_link_libraries(pvm PRIVATE CLI11::CLI11)
endif()

# The edges (DESIGN.md): the virtual world and the serving layer depend on the core, never the reverse.
# Each has its own CMake file, which defines pvm_<area> and links it into the pvm executable.
foreach(edge sim serve)
  if(EXISTS ${CMAKE_SOURCE_DIR}/cmake/${edge}.cmake)
    include(${CMAKE_SOURCE_DIR}/cmake/${edge}.cmake)
  endif()
endforeach()

enable_testing()
find_package(GTest REQUIRED)
# One test program per area: tests/unit/<area>/*.cpp -> test_<area>, linked against that area only, so
# each area can be built and tested on its own. tests/integration drives the `pvm` command.
file(GLOB test_areas LIST_DIRECTORIES true RELATIVE ${CMAKE_SOURCE_DIR}/tests/unit ${CMAKE_SOURCE_DIR}/tests/unit/*)
function(pvm_test name lib)
  add_executable(${name} ${ARGN} ${CMAKE_SOURCE_DIR}/tests/test_support.cpp)
  target_link_libraries(${name} PRIVATE ${lib} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE PVM_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                             PVM_BINARY_DIR="${CMAKE_BINARY_DIR}" PVM_EXE="${CMAKE_BINARY_DIR}/pvm")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 1200)
endfunction()
foreach(area ${test_areas})
  if(IS_DIRECTORY ${CMAKE_SOURCE_DIR}/tests/unit/${area})
    file(GLOB tsrcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/unit/${area}/*.cpp)
    if(tsrcs)
      pvm_test(test_${area} pvm_${area} ${tsrcs})
    endif()
  endif()
endforeach()
file(GLOB itsrcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/integration/*.cpp)
if(itsrcs)
  pvm_test(test_integration pvm_train ${itsrcs})
  add_dependencies(test_integration pvm)
endif()

find_package(benchmark QUIET)
if(benchmark_FOUND)
  file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
  foreach(b ${bench_srcs})
    get_filename_component(bn ${b} NAME_WE)
    add_executable(${bn} ${b})
    # Only the network and the speed measurement: no video decoding or tracking libraries mapped, so
    # the whole process's peak RSS is the model's (BM_Memory).
    target_link_libraries(${bn} PRIVATE pvm_speed benchmark::benchmark)
    target_compile_definitions(${bn} PRIVATE PVM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  endforeach()
endif()
