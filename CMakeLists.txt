cmake_minimum_required(VERSION 3.25)
project(MirrorCap VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MIRRORCAP_BUILD_TESTS "Build the unit and replay tests" ON)
option(MIRRORCAP_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(MIRRORCAP_BUILD_LIVE "Build live capture (V4L2, libcamera) and recording" ON)

# The Qt operator application (ui/, build/mirrorcap-gui): on when Qt 6 Widgets and Charts are
# found; the CLI and the libraries never need Qt.
find_package(Qt6 QUIET COMPONENTS Widgets Charts)
if(Qt6Widgets_FOUND AND Qt6Charts_FOUND)
  set(mirrorcap_gui_default ON)
else()
  set(mirrorcap_gui_default OFF)
endif()
option(MIRRORCAP_BUILD_GUI "Build the Qt operator application (needs Qt 6 Widgets and Charts)" ${mirrorcap_gui_default})

option(MIRRORCAP_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang; scripts/fuzz.sh)" OFF)

add_compile_options(-Wall -Wextra)
if(MIRRORCAP_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MIRRORCAP_BUILD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Every library instrumented for the fuzzers, with AddressSanitizer and UBSan (UB aborts).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
# Qt and libcamera both use 'signals'/'slots'; keep them as plain identifiers everywhere.
add_compile_definitions(QT_NO_KEYWORDS)

find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio video calib3d features2d aruco)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

# The CLI lands at build/mirrorcap (a contract); other programs too, for one place to look.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

add_subdirectory(common)
add_subdirectory(capture)
add_subdirectory(calib)
add_subdirectory(tracking)
add_subdirectory(reconstruction)
add_subdirectory(fixtures)
add_subdirectory(jobs)
if(MIRRORCAP_BUILD_GUI AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/ui/CMakeLists.txt)
  add_subdirectory(ui)
endif()
add_subdirectory(cli)

if(MIRRORCAP_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(MIRRORCAP_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
if(MIRRORCAP_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
