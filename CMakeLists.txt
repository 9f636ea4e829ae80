cmake_minimum_required(VERSION 3.18)
project(prix LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# One -fPIC everywhere (not -fPIE for executables) so every target can reuse the torch PCH.
add_compile_options(-fPIC)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")

option(PRIX_BUILD_TESTS "Build the GoogleTest suites" ON)
set(PRIX_SANITIZE "" CACHE STRING "address|undefined: build with a sanitizer")
# libFuzzer targets for the file readers (fuzz/, scripts/fuzz.sh): needs clang.
option(PRIX_FUZZ "Build the libFuzzer targets (clang only)" OFF)
if(PRIX_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(PRIX_SANITIZE)
  add_compile_options(-fsanitize=${PRIX_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${PRIX_SANITIZE})
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# Torch: Debian's libtorch-dev or any official LibTorch (CPU or CUDA) given via CMAKE_PREFIX_PATH.
find_package(Torch REQUIRED)
# OpenCV: its CMake config ships only in the meta package libopencv-dev; the per-module Debian
# packages (libopencv-{core,imgproc,imgcodecs}-dev) are enough, so fall back to plain lookup.
find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs)
if(NOT OpenCV_FOUND)
  find_path(PRIX_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(m core imgproc imgcodecs)
    find_library(PRIX_OPENCV_${m} opencv_${m} REQUIRED)
    add_library(opencv_${m} UNKNOWN IMPORTED)
    set_target_properties(opencv_${m} PROPERTIES IMPORTED_LOCATION ${PRIX_OPENCV_${m}}
                          INTERFACE_INCLUDE_DIRECTORIES ${PRIX_OPENCV_INCLUDE})
  endforeach()
endif()
find_package(GEOS REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 QUIET)
find_package(SQLite3 REQUIRED)
find_package(PROJ REQUIRED CONFIG)  # nuPlan GeoPackage maps: layer CRS -> the map's UTM frame
find_package(Threads REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # SHA-1 of golden-case names (NAVSIM-style tokens)
find_package(JPEG REQUIRED)  # strict JPEG decoding and encoding (core/image_io): libjpeg-turbo, as OpenCV uses
find_package(GIF REQUIRED)   # the closed-loop report's animated replays (report/drive_report)
find_package(PNG REQUIRED)   # PNG reading / writing (core/image_io); OpenCV's imgcodecs only in the tensor module and tests
# libzip reads torch's zip checkpoints. Debian's libzip CMake config also demands the zip tools
# (libzip-tools), so it is found through pkg-config instead.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)

set(PRIX_WARNINGS -Wall -Wextra -Wno-unused-parameter -Wno-sign-compare)

# One static library per area (DESIGN.md). Sources are globbed so a new file needs no CMake edit.
function(prix_area name)
  cmake_parse_arguments(A "" "" "DEPS" ${ARGN})
  file(GLOB _src CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${name}/*.cpp)
  if(_src)
    add_library(prix_${name} STATIC ${_src})
    target_include_directories(prix_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
    target_compile_options(prix_${name} PRIVATE ${PRIX_WARNINGS})
    target_link_libraries(prix_${name} PUBLIC ${A_DEPS})
  else()  # area not written yet: a header-only placeholder keeps the graph intact
    add_library(prix_${name} INTERFACE)
    target_include_directories(prix_${name} INTERFACE ${PROJECT_SOURCE_DIR}/include)
    target_link_libraries(prix_${name} INTERFACE ${A_DEPS})
  endif()
endfunction()

# Torch-heavy targets share one precompiled header.
set(PRIX_TORCH_PCH ${PROJECT_SOURCE_DIR}/include/prix/core/torch_pch.h)

# The git revision is embedded at build time (checkpoints, anchors, reports and --version say
# which code made them, wherever the binary runs): regenerated on every build, rewritten only
# when it changes.
set(PRIX_BUILD_INFO_CPP ${CMAKE_BINARY_DIR}/generated/build_info.cpp)
add_custom_target(prix_git_revision
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${PRIX_BUILD_INFO_CPP} -P ${PROJECT_SOURCE_DIR}/cmake/git_revision.cmake
  BYPRODUCTS ${PRIX_BUILD_INFO_CPP}
  COMMENT "git revision")
add_library(prix_build_info STATIC ${PRIX_BUILD_INFO_CPP})
target_include_directories(prix_build_info PUBLIC ${PROJECT_SOURCE_DIR}/include)
add_dependencies(prix_build_info prix_git_revision)

prix_area(core DEPS yaml-cpp nlohmann_json::nlohmann_json Threads::Threads prix_build_info)
# Image decoding is core's own business: private, so its include paths do not reach every area.
target_link_libraries(prix_core PRIVATE JPEG::JPEG PNG::PNG opencv_core opencv_imgproc)
prix_area(io DEPS prix_core PkgConfig::LIBZIP)
prix_area(torchutil DEPS prix_core ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS})
prix_area(geom DEPS prix_core GEOS::geos_c)
prix_area(scene DEPS prix_geom prix_io SQLite::SQLite3 PROJ::proj)
prix_area(world DEPS prix_scene opencv_core opencv_imgproc)
# data: its torch-free half (camera crop / stitch / resize, status vector, BEV raster, the
# `--data SPEC` parser) is a library of its own, so the light `prix` executable (torch-free
# verbs, fast start) uses it without loading LibTorch; builders and loader are the tensor half.
set(PRIX_DATA_CORE_SRC ${PROJECT_SOURCE_DIR}/src/data/features.cpp ${PROJECT_SOURCE_DIR}/src/data/source_spec.cpp)
add_library(prix_data_core STATIC ${PRIX_DATA_CORE_SRC})
target_include_directories(prix_data_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_options(prix_data_core PRIVATE ${PRIX_WARNINGS})
target_link_libraries(prix_data_core PUBLIC prix_scene opencv_core opencv_imgproc)
prix_area(data DEPS prix_data_core prix_scene prix_torchutil opencv_core opencv_imgproc SQLite::SQLite3)
get_target_property(_data_src prix_data SOURCES)
list(REMOVE_ITEM _data_src ${PRIX_DATA_CORE_SRC})
set_target_properties(prix_data PROPERTIES SOURCES "${_data_src}")
prix_area(model DEPS prix_torchutil prix_io)
prix_area(eval DEPS prix_scene prix_world prix_io opencv_core opencv_imgproc)
target_link_libraries(prix_eval PRIVATE OpenSSL::Crypto)
prix_area(viz DEPS prix_scene prix_data_core opencv_core opencv_imgproc)
# The HTML report (torch-free): its page template is compiled in from src/report/assets.
prix_area(report DEPS prix_eval prix_viz GIF::GIF)
set(PRIX_REPORT_ASSETS ${PROJECT_SOURCE_DIR}/src/report/assets)
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/generated/report_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DASSET_DIR=${PRIX_REPORT_ASSETS} -DOUT=${CMAKE_BINARY_DIR}/generated/report_assets.cpp
          -P ${PRIX_REPORT_ASSETS}/embed.cmake
  DEPENDS ${PRIX_REPORT_ASSETS}/embed.cmake ${PRIX_REPORT_ASSETS}/template.html ${PRIX_REPORT_ASSETS}/report.css
          ${PRIX_REPORT_ASSETS}/report.js ${PRIX_REPORT_ASSETS}/drive.html ${PRIX_REPORT_ASSETS}/drive.js
  COMMENT "Embedding the report page template")
target_sources(prix_report PRIVATE ${CMAKE_BINARY_DIR}/generated/report_assets.cpp)
target_compile_definitions(prix_report PRIVATE PRIX_VERSION_STRING="0.1.0")
prix_area(train DEPS prix_model prix_data prix_eval prix_infer)
prix_area(infer DEPS prix_model prix_data prix_viz)
# prix_torchutil owns the one torch PCH; every torch-heavy target reuses it.
target_precompile_headers(prix_torchutil PRIVATE ${PRIX_TORCH_PCH})
foreach(t data model train infer)
  get_target_property(_type prix_${t} TYPE)
  if(_type STREQUAL "STATIC_LIBRARY")
    target_precompile_headers(prix_${t} REUSE_FROM prix_torchutil)
  endif()
endforeach()

# The `prix` command is two binaries (apps/prix/tensor_module.h): the light executable holds the
# torch-free verbs and starts in tens of milliseconds; libprix_tensor.so holds the verbs that run
# the model and is loaded (dlopen) only by command lines that need it, because loading LibTorch's
# ~290 shared libraries costs every call 1.3-1.6 s. A new verb file goes into one of the lists.
set(PRIX_APP_DIR ${PROJECT_SOURCE_DIR}/apps/prix)
set(PRIX_LIGHT_VERBS world convert eval show drive)
set(PRIX_TENSOR_VERBS anchors bench demo forward plan train weights)
set(PRIX_LIGHT_SRC ${PRIX_APP_DIR}/main.cpp ${PRIX_APP_DIR}/verb.cpp ${PRIX_APP_DIR}/tensor_module.cpp)
foreach(v ${PRIX_LIGHT_VERBS})
  list(APPEND PRIX_LIGHT_SRC ${PRIX_APP_DIR}/${v}.cpp)
endforeach()
set(PRIX_TENSOR_SRC ${PRIX_APP_DIR}/verb.cpp ${PRIX_APP_DIR}/common.cpp ${PRIX_APP_DIR}/tensor_entry.cpp)
foreach(v ${PRIX_TENSOR_VERBS})
  list(APPEND PRIX_TENSOR_SRC ${PRIX_APP_DIR}/${v}.cpp)
endforeach()
# Every apps/prix/*.cpp must be in exactly one half (or both, as verb.cpp).
file(GLOB _app_all CONFIGURE_DEPENDS ${PRIX_APP_DIR}/*.cpp)
foreach(f ${_app_all})
  if(NOT f IN_LIST PRIX_LIGHT_SRC AND NOT f IN_LIST PRIX_TENSOR_SRC)
    message(FATAL_ERROR "${f}: add the verb to PRIX_LIGHT_VERBS or PRIX_TENSOR_VERBS in CMakeLists.txt")
  endif()
endforeach()

add_library(prix_tensor MODULE ${PRIX_TENSOR_SRC})
target_compile_options(prix_tensor PRIVATE ${PRIX_WARNINGS})
target_link_libraries(prix_tensor PRIVATE prix_infer prix_train prix_eval prix_report prix_viz prix_world prix_data prix_model opencv_imgcodecs)
# Only prix_tensor_api leaves the module: the static libraries it carries (its own copy of the
# torch-free areas too) stay private, so nothing interposes between the two halves.
target_link_options(prix_tensor PRIVATE -Wl,--exclude-libs,ALL -Wl,--no-undefined)
target_precompile_headers(prix_tensor REUSE_FROM prix_torchutil)
target_compile_definitions(prix_tensor PRIVATE PRIX_SOURCE_CONFIGS="${PROJECT_SOURCE_DIR}/configs")
if(CLI11_FOUND)
  target_link_libraries(prix_tensor PRIVATE CLI11::CLI11)
endif()

add_executable(prix ${PRIX_LIGHT_SRC})
target_compile_options(prix PRIVATE ${PRIX_WARNINGS})
target_link_libraries(prix PRIVATE prix_report prix_eval prix_viz prix_world prix_data_core prix_scene ${CMAKE_DL_LIBS})
target_compile_definitions(prix PRIVATE PRIX_SOURCE_CONFIGS="${PROJECT_SOURCE_DIR}/configs")
if(CLI11_FOUND)
  target_link_libraries(prix PRIVATE CLI11::CLI11)
endif()
# The include rule (docs/design.md): a lower area never includes a higher one; checked at every build.
add_custom_target(include_rule ALL COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_includes.sh
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} COMMENT "Checking the include rule (scripts/check_includes.sh)" VERBATIM)
add_dependencies(prix include_rule)
# Building prix builds both halves (the tests and scripts run build/prix).
add_dependencies(prix prix_tensor)

if(PRIX_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # Fixture scripts (tests/fixtures/*.py) need Debian's python3 with NumPy, Pillow and pyproj
  # (scripts/setup.sh installs them); prefer it over any python3 earlier on PATH.
  find_program(PRIX_FIXTURE_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(NOT PRIX_FIXTURE_PYTHON)
    find_program(PRIX_FIXTURE_PYTHON python3 REQUIRED)
  endif()
  # One GoogleTest executable per area: tests/<area>/test_*.cpp -> test_<area>.
  function(prix_area_tests area)
    file(GLOB _t CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/${area}/test_*.cpp)
    if(_t)
      add_executable(test_${area} ${_t})
      target_link_libraries(test_${area} PRIVATE prix_${area} ${ARGN} opencv_imgcodecs GTest::gtest_main)
      target_compile_options(test_${area} PRIVATE ${PRIX_WARNINGS})
      target_compile_definitions(test_${area} PRIVATE
        PRIX_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PRIX_FIXTURES_DIR="${PROJECT_SOURCE_DIR}/tests/fixtures"
        PRIX_BINARY="$<TARGET_FILE:prix>" PRIX_BUILD_DIR="${CMAKE_BINARY_DIR}" PRIX_PYTHON="${PRIX_FIXTURE_PYTHON}")
      add_dependencies(test_${area} prix)
      gtest_discover_tests(test_${area} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 1200)
    endif()
  endfunction()
  prix_area_tests(core)
  target_link_libraries(test_core PRIVATE opencv_core opencv_imgproc opencv_imgcodecs)  # image_io tests write pictures
  prix_area_tests(io)
  prix_area_tests(torchutil)
  prix_area_tests(geom)
  prix_area_tests(scene)
  prix_area_tests(world)
  prix_area_tests(data prix_world)  # tests build features of generated world scenes
  prix_area_tests(model prix_world)  # camera sampling is checked against the world's rig
  prix_area_tests(eval)
  prix_area_tests(viz)
  prix_area_tests(report)
  prix_area_tests(train)
  prix_area_tests(infer)
  # The report in a real browser: Debian's chromium driven by puppeteer-core (scripts/setup.sh
  # installs both; a missing one fails this test with that hint rather than skipping it).
  find_program(PRIX_NODE node)
  if(NOT PRIX_NODE)
    set(PRIX_NODE node)
  endif()
  add_test(NAME report_browser
           COMMAND ${PRIX_NODE} ${PROJECT_SOURCE_DIR}/tests/browser/report_test.js --prix $<TARGET_FILE:prix>
                   --test-report $<TARGET_FILE:test_report> --source ${PROJECT_SOURCE_DIR}
                   --work ${CMAKE_BINARY_DIR}/report-browser)
  set_tests_properties(report_browser PROPERTIES TIMEOUT 300)
  foreach(t torchutil data model train infer)
    if(TARGET test_${t})
      target_precompile_headers(test_${t} REUSE_FROM prix_torchutil)
    endif()
  endforeach()
endif()

if(PRIX_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---- the `prix` Python module (python/, docs/python.md) ----
# Built into build/python/prix/ only when Python 3 (interpreter + headers) and pybind11 are found
# (Debian: python3-dev, pybind11-dev), so the C++ build never needs Python:
#   PYTHONPATH=build/python python3 -c 'import prix'
# prix._prix is torch-free (fast import); prix._planner links prix_infer and is imported only by
# prix.Planner and checkpoint agents.
# Debian's python3 (with python3-numpy, python3-pytest) over any other python3 earlier on PATH,
# unless one is named (-DPython3_EXECUTABLE=...).
if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development QUIET)
if(Python3_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
if(Python3_FOUND AND pybind11_FOUND)
  set(PRIX_PY_OUT ${CMAKE_BINARY_DIR}/python/prix)
  file(GLOB _py_core_src CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/python/src/*.cpp)
  list(REMOVE_ITEM _py_core_src ${PROJECT_SOURCE_DIR}/python/src/planner.cpp)
  pybind11_add_module(prix_python_core MODULE ${_py_core_src})
  target_link_libraries(prix_python_core PRIVATE prix_report prix_eval prix_world prix_data_core prix_scene)
  pybind11_add_module(prix_python_planner MODULE ${PROJECT_SOURCE_DIR}/python/src/planner.cpp)
  target_link_libraries(prix_python_planner PRIVATE prix_infer prix_eval prix_world prix_data prix_model)
  foreach(t prix_python_core prix_python_planner)
    target_compile_options(${t} PRIVATE ${PRIX_WARNINGS})
    # The static libraries each carries stay private (the two halves share no symbols).
    target_link_options(${t} PRIVATE -Wl,--exclude-libs,ALL)
    set_target_properties(${t} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PRIX_PY_OUT})
  endforeach()
  set_target_properties(prix_python_core PROPERTIES OUTPUT_NAME _prix)
  set_target_properties(prix_python_planner PROPERTIES OUTPUT_NAME _planner)
  file(GLOB _py_pkg CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/python/prix/*.py)
  set(_py_pkg_out "")
  foreach(f ${_py_pkg})
    get_filename_component(_n ${f} NAME)
    add_custom_command(OUTPUT ${PRIX_PY_OUT}/${_n} COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${PRIX_PY_OUT}/${_n}
                       DEPENDS ${f} COMMENT "python/prix/${_n}")
    list(APPEND _py_pkg_out ${PRIX_PY_OUT}/${_n})
  endforeach()
  add_custom_target(prix_python ALL DEPENDS ${_py_pkg_out})
  add_dependencies(prix_python prix_python_core prix_python_planner)
  if(PRIX_BUILD_TESTS)
    add_test(NAME python_tests COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(python_tests PROPERTIES TIMEOUT 1200
      ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_BINARY_DIR}/python;PRIX_BINARY=$<TARGET_FILE:prix>;PRIX_BUILD_DIR=${CMAKE_BINARY_DIR};PRIX_SOURCE_DIR=${PROJECT_SOURCE_DIR};PRIX_FIXTURE_PYTHON=${PRIX_FIXTURE_PYTHON}")
  endif()
else()
  message(STATUS "prix Python module: not built (needs python3-dev and pybind11-dev)")
endif()
