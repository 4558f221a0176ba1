cmake_minimum_required(VERSION 3.22)
# RelWithDebInfo with line tables only (-g1): every stack trace (sanitizers,
# crashes, gdb backtraces) keeps file:line, and the build is about a third
# faster with objects a tenth the size of full -g (docs/decisions/0080). A new
# build directory picks this up; pass -DCMAKE_CXX_FLAGS_RELWITHDEBINFO to differ.
set(CMAKE_C_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG" CACHE STRING "Flags for RelWithDebInfo builds (C)")
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG" CACHE STRING "Flags for RelWithDebInfo builds (C++)")
# C is enabled because Debian's ITK config runs C checks.
project(fracrecon VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(FRACRECON_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FRACRECON_WERROR "Treat warnings as errors" OFF)
option(FRACRECON_BUILD_TESTS "Build the test suite" ON)
option(FRACRECON_BUILD_BENCH "Build the benchmarks" ON)
option(FRACRECON_WITH_SERVER "Build fracrecond" ON)
option(FRACRECON_FUZZ "Build the libFuzzer targets in fuzz/ (clang; forces ASan + UBSan; see script/fuzz)" OFF)
if(FRACRECON_FUZZ)
  set(FRACRECON_SANITIZE ON CACHE BOOL "" FORCE)
  # Coverage for libFuzzer in every target; the fuzz executables link its main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# gold (binutils) links the ~90 executables, each against ITK/VTK/gRPC, in
# about half the time of the default BFD ld (docs/decisions/0080). GCC only:
# with clang's ASan runtime gold warns about every instrumentation symbol.
option(FRACRECON_GOLD "Link with gold when the toolchain has it (GCC)" ON)
if(FRACRECON_GOLD AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  include(CheckLinkerFlag)
  check_linker_flag(CXX "-fuse-ld=gold" FRACRECON_LINKER_GOLD)
  if(FRACRECON_LINKER_GOLD)
    add_link_options(-fuse-ld=gold)
  endif()
endif()

# Warnings apply to our targets only; toolkit headers come in as SYSTEM.
add_library(fracrecon_warnings INTERFACE)
target_compile_options(fracrecon_warnings INTERFACE -Wall -Wextra -Wpedantic
  $<$<BOOL:${FRACRECON_WERROR}>:-Werror>)
if(FRACRECON_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(DCMTK REQUIRED CONFIG)
find_package(OpenJPEG REQUIRED CONFIG)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(nanoflann REQUIRED)
find_package(CLI11 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(ITK 5.2 REQUIRED COMPONENTS
  ITKCommon ITKIOImageBase ITKIONIFTI ITKImageGrid ITKImageFilterBase
  ITKSmoothing ITKDistanceMap ITKConnectedComponents ITKLabelMap ITKThresholding
  ITKImageStatistics ITKMathematicalMorphology ITKBinaryMathematicalMorphology)
find_package(VTK 9.1 REQUIRED COMPONENTS
  CommonCore CommonDataModel CommonExecutionModel FiltersCore FiltersGeneral
  FiltersModeling FiltersSources FiltersGeometry ImagingCore ImagingStencil
  ImagingGeneral)

# Toolkit wrappers: link these PRIVATE from the .cc adapters that need them.
add_library(fracrecon_itk INTERFACE)
target_include_directories(fracrecon_itk SYSTEM INTERFACE ${ITK_INCLUDE_DIRS})
target_link_libraries(fracrecon_itk INTERFACE ${ITK_LIBRARIES})
add_library(fracrecon_vtk INTERFACE)
target_link_libraries(fracrecon_vtk INTERFACE ${VTK_LIBRARIES})

add_subdirectory(engine)
if(FRACRECON_SANITIZE)
  # ITK 5.2's neighbourhood iterators form pointers outside the image buffer
  # (boundary offsets they never dereference); UBSan's pointer-overflow check
  # stops on them inside ITK's own headers. The check is off for the adapter
  # files that instantiate those templates, and on everywhere else.
  set_source_files_properties(engine/segment/image_filters.cc DIRECTORY engine/segment
    PROPERTIES COMPILE_OPTIONS -fno-sanitize=pointer-overflow)
  set_source_files_properties(engine/io/nifti_itk.cc DIRECTORY engine/io
    PROPERTIES COMPILE_OPTIONS -fno-sanitize=pointer-overflow)
endif()
add_subdirectory(client)
if(FRACRECON_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(FRACRECON_WITH_SERVER)
  add_subdirectory(server)
endif()

if(FRACRECON_FUZZ)
  add_subdirectory(fuzz)
endif()

if(FRACRECON_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
