# magcal for C and C++ users: builds the Rust library with cargo and installs
#
#   lib/libmagcal.so.X.Y.Z, lib/libmagcal.so.0.Y (X.Y.Z = 0.Y.Z) or .so.X, lib/libmagcal.so
#   lib/libmagcal.a
#   include/magcal.h (and include/magcal.hpp)
#   lib/pkgconfig/magcal.pc
#   lib/cmake/magcal/magcalConfig.cmake, magcalConfigVersion.cmake
#   share/licenses/magcal/LICENSE-MIT, LICENSE-APACHE
#
#   cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
#   cmake --build build
#   cmake --install build --prefix <prefix>
#
# in three install components, as distributions split packages:
#   Runtime      lib/libmagcal.so.X.Y.Z and lib/libmagcal.so.X
#   Development  lib/libmagcal.so, lib/libmagcal.a, the headers, magcal.pc,
#                the CMake package
#   Licenses     share/licenses/magcal/
# (`cmake --install build --component Development`).
#
# MAGCAL_CARGO_TARGET=<triple> cross-compiles (cargo --target <triple>);
# with BUILD_TESTING (CTest's option, ON by default at the top level) the
# C and C++ test programs are built and `ctest` runs them.
#
# Everything installed is relocatable: the pkg-config file and the CMake
# package find the prefix from their own location.
#
# Used through add_subdirectory() or FetchContent, it defines the same
# targets as the installed package, magcal::magcal (shared) and
# magcal::magcal_static, as aliases, and no install rules unless
# MAGCAL_INSTALL is ON.
#
# Cargo sets no SONAME on a cdylib (rust-lang/cargo#5045): this build
# passes it to the link (`-C link-arg=-Wl,-soname,...`), as the Python
# build and the tests do.
cmake_minimum_required(VERSION 3.16)

# The version is Cargo.toml's [package] version, read here so that there is
# one place to change it. A pre-release or build suffix ("0.2.0-rc.1") is
# kept for magcal.pc and dropped for CMake's numeric version.
file(READ "${CMAKE_CURRENT_LIST_DIR}/Cargo.toml" _magcal_toml)
string(FIND "${_magcal_toml}" "[package]" _magcal_at)
if(_magcal_at LESS 0)
  message(FATAL_ERROR "magcal: no [package] table in ${CMAKE_CURRENT_LIST_DIR}/Cargo.toml")
endif()
string(SUBSTRING "${_magcal_toml}" ${_magcal_at} -1 _magcal_toml)
# Keep [package] only: cut at the next line that opens a table.
string(REGEX REPLACE "\n[ \t]*\\[.*" "" _magcal_toml "${_magcal_toml}")
if(NOT _magcal_toml MATCHES "\n[ \t]*version[ \t]*=[ \t]*\"(([0-9]+)\\.([0-9]+)\\.([0-9]+)[^\"]*)\"")
  message(FATAL_ERROR "magcal: no version = \"X.Y.Z\" in the [package] table of Cargo.toml")
endif()
set(MAGCAL_VERSION_STRING "${CMAKE_MATCH_1}")
set(_magcal_numeric "${CMAKE_MATCH_2}.${CMAKE_MATCH_3}.${CMAKE_MATCH_4}")
unset(_magcal_toml)
unset(_magcal_at)

project(magcal
  VERSION ${_magcal_numeric}
  DESCRIPTION "Magnetic compass calibration with a small robust neural network"
  LANGUAGES C)

if(NOT CMAKE_SYSTEM_NAME STREQUAL "Linux")
  # The SONAME, the symlinks and the system library list are those of Linux
  # (ELF, GNU-style linker); other systems need their own rules.
  message(FATAL_ERROR "magcal: the CMake build supports Linux only (this is ${CMAKE_SYSTEM_NAME})")
endif()

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  set(_magcal_top_level ON)
else()
  set(_magcal_top_level OFF)
endif()
option(MAGCAL_INSTALL "Generate magcal's install rules (default: when magcal is the top-level project)"
  ${_magcal_top_level})

# --- cargo -----------------------------------------------------------------

# $CARGO first (cargo sets it for the programs it runs, so a CMake build
# started from `cargo test` uses the same cargo), then PATH and ~/.cargo/bin.
if(NOT "$ENV{CARGO}" STREQUAL "")
  set(MAGCAL_CARGO "$ENV{CARGO}" CACHE FILEPATH "The cargo executable")
endif()
find_program(MAGCAL_CARGO cargo
  PATHS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin"
  DOC "The cargo executable")
if(NOT MAGCAL_CARGO)
  message(FATAL_ERROR "magcal: cargo not found: install Rust (https://rustup.rs) or pass -DMAGCAL_CARGO=/path/to/cargo")
endif()

# rustc, for the list of system libraries below: $RUSTC as cargo does, else
# the rustc beside cargo (a rustup proxy or the toolchain's own).
if(NOT "$ENV{RUSTC}" STREQUAL "")
  set(MAGCAL_RUSTC "$ENV{RUSTC}" CACHE FILEPATH "The rustc executable cargo uses")
endif()
get_filename_component(_magcal_cargo_dir "${MAGCAL_CARGO}" DIRECTORY)
find_program(MAGCAL_RUSTC rustc
  HINTS "${_magcal_cargo_dir}"
  PATHS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin"
  DOC "The rustc executable cargo uses")
if(NOT MAGCAL_RUSTC)
  message(FATAL_ERROR "magcal: rustc not found beside ${MAGCAL_CARGO}: pass -DMAGCAL_RUSTC=/path/to/rustc")
endif()

# The cargo profile: release for the optimised build types, dev otherwise.
set(MAGCAL_CARGO_PROFILE "" CACHE STRING
  "Cargo profile (empty: release for Release, RelWithDebInfo and MinSizeRel, dev otherwise)")
if(MAGCAL_CARGO_PROFILE)
  set(_magcal_profile "${MAGCAL_CARGO_PROFILE}")
elseif(CMAKE_BUILD_TYPE MATCHES "^(Release|RelWithDebInfo|MinSizeRel)$")
  set(_magcal_profile release)
elseif(CMAKE_CONFIGURATION_TYPES)
  # A multi-config generator builds one cargo profile for every configuration.
  set(_magcal_profile release)
else()
  set(_magcal_profile dev)
endif()
if(_magcal_profile STREQUAL "release")
  set(_magcal_profile_args --release)
  set(_magcal_profile_dir release)
elseif(_magcal_profile STREQUAL "dev")
  set(_magcal_profile_args "")
  set(_magcal_profile_dir debug)
else()
  set(_magcal_profile_args --profile "${_magcal_profile}")
  set(_magcal_profile_dir "${_magcal_profile}")
endif()

# cargo's own target directory, inside this build directory by default so
# that the CMake build never waits for (or invalidates) a `cargo test` in
# target/. Point it at <repo>/target to share the compiled dependencies.
set(MAGCAL_CARGO_TARGET_DIR "${CMAKE_CURRENT_BINARY_DIR}/cargo" CACHE PATH
  "cargo --target-dir for the CMake build")
set(MAGCAL_CARGO_FLAGS "" CACHE STRING "Extra arguments to cargo rustc, a ;-list (e.g. --locked)")
# Cross builds: cargo then writes into <target dir>/<triple>/<profile>/.
set(MAGCAL_CARGO_TARGET "" CACHE STRING
  "Rust target triple to build for (cargo --target; empty: the host)")
if(MAGCAL_CARGO_FLAGS MATCHES "(^|;)--target(=|;|$)")
  # The copy step would look in the host's output directory, and with a
  # shared target directory silently stage a host library.
  message(FATAL_ERROR "magcal: pass the target as -DMAGCAL_CARGO_TARGET=<triple>, "
    "not in MAGCAL_CARGO_FLAGS (${MAGCAL_CARGO_FLAGS})")
endif()
if(MAGCAL_CARGO_TARGET)
  set(_magcal_target_args --target "${MAGCAL_CARGO_TARGET}")
  set(_magcal_rustc_target_args --target "${MAGCAL_CARGO_TARGET}")
else()
  set(_magcal_target_args "")
  set(_magcal_rustc_target_args "")
endif()

# --- the system libraries a static link needs ------------------------------

# `--print native-static-libs` of a staticlib: the libraries Rust's standard
# library needs when libmagcal.a is linked into a C program. rustc prints them
# for an empty staticlib as it does for magcal's (which links no system
# library of its own), in a fraction of a second and without building
# magcal at configure time. tests/install.rs checks the result against
# `cargo rustc --release --lib --crate-type staticlib -- --print native-static-libs`.
set(MAGCAL_NATIVE_STATIC_LIBS "" CACHE STRING
  "System libraries a static link of libmagcal.a needs, a ;-list (empty: ask rustc)")
if(NOT MAGCAL_NATIVE_STATIC_LIBS STREQUAL "")
  set(_magcal_native_libs ${MAGCAL_NATIVE_STATIC_LIBS})
else()
  set(_magcal_probe "${CMAKE_CURRENT_BINARY_DIR}/native-static-libs")
  file(MAKE_DIRECTORY "${_magcal_probe}")
  file(WRITE "${_magcal_probe}/probe.rs"
    "// Empty: a staticlib carries Rust's std, whose system libraries rustc prints.\n")
  execute_process(
    COMMAND "${MAGCAL_RUSTC}" --crate-type staticlib --crate-name magcal_probe --edition 2021
            ${_magcal_rustc_target_args}
            --print native-static-libs -o "${_magcal_probe}/libmagcal_probe.a" "${_magcal_probe}/probe.rs"
    # rustup picks the toolchain by directory: the same one as cargo's.
    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
    RESULT_VARIABLE _magcal_rc
    OUTPUT_VARIABLE _magcal_out
    ERROR_VARIABLE _magcal_out)
  if(NOT _magcal_rc EQUAL 0 OR NOT _magcal_out MATCHES "native-static-libs: ([^\r\n]*)")
    message(FATAL_ERROR "magcal: `${MAGCAL_RUSTC} --print native-static-libs` failed (${_magcal_rc}):\n"
      "${_magcal_out}\nPass -DMAGCAL_NATIVE_STATIC_LIBS=\"-lgcc_s;-lutil;...\" to skip it.")
  endif()
  separate_arguments(_magcal_native_libs UNIX_COMMAND "${CMAKE_MATCH_1}")
  file(REMOVE "${_magcal_probe}/libmagcal_probe.a")
endif()
string(REPLACE ";" " " MAGCAL_NATIVE_STATIC_LIBS_PC "${_magcal_native_libs}")

message(STATUS "magcal ${MAGCAL_VERSION_STRING}: ${MAGCAL_CARGO}, profile ${_magcal_profile}, "
  "target dir ${MAGCAL_CARGO_TARGET_DIR}, Rust target ${MAGCAL_CARGO_TARGET}")
message(STATUS "magcal: a static link needs ${MAGCAL_NATIVE_STATIC_LIBS_PC}")

# --- build: cargo, then the versioned file names ---------------------------

# While the major version is 0 every minor version may change the ABI, so
# the SONAME carries it (cargo-c's rule): libmagcal.so.0.2. From 1.0 on,
# the major version alone: libmagcal.so.1. bindings/python/setup.py and
# tests/common apply the same rule.
if(PROJECT_VERSION_MAJOR EQUAL 0)
  set(MAGCAL_SONAME "libmagcal.so.0.${PROJECT_VERSION_MINOR}")
  set(_magcal_compatibility SameMinorVersion)
else()
  set(MAGCAL_SONAME "libmagcal.so.${PROJECT_VERSION_MAJOR}")
  set(_magcal_compatibility SameMajorVersion)
endif()
set(MAGCAL_SHARED_FILE "libmagcal.so.${PROJECT_VERSION}")
if(MAGCAL_CARGO_TARGET)
  set(_magcal_cargo_out "${MAGCAL_CARGO_TARGET_DIR}/${MAGCAL_CARGO_TARGET}/${_magcal_profile_dir}")
else()
  set(_magcal_cargo_out "${MAGCAL_CARGO_TARGET_DIR}/${_magcal_profile_dir}")
endif()
# The libraries under the names they are installed with, for the build tree.
set(_magcal_stage "${CMAKE_CURRENT_BINARY_DIR}/lib")
file(MAKE_DIRECTORY "${_magcal_stage}")
file(CREATE_LINK "${MAGCAL_SHARED_FILE}" "${_magcal_stage}/${MAGCAL_SONAME}" SYMBOLIC)
file(CREATE_LINK "${MAGCAL_SONAME}" "${_magcal_stage}/libmagcal.so" SYMBOLIC)

# Always run (the SYMBOLIC output never exists): cargo knows when the
# library is up to date (then it takes a fraction of a second), and
# copy_if_different leaves the staged files, and so the programs linked
# against them, alone. The staged files are outputs of this one command of
# this one target, which is what CMake's install_prep targets need to know
# (CMake 4 warns about installing mere BYPRODUCTS).
set(_magcal_always "${CMAKE_CURRENT_BINARY_DIR}/magcal_cargo_always_runs")
set_source_files_properties("${_magcal_always}" PROPERTIES SYMBOLIC TRUE)
add_custom_command(
  OUTPUT "${_magcal_stage}/${MAGCAL_SHARED_FILE}" "${_magcal_stage}/libmagcal.a" "${_magcal_always}"
  # The crate builds an rlib by default; the C library is asked for.
  COMMAND "${MAGCAL_CARGO}" rustc --lib ${_magcal_profile_args} ${_magcal_target_args}
          --features capi --crate-type cdylib,staticlib
          --manifest-path "${CMAKE_CURRENT_SOURCE_DIR}/Cargo.toml"
          --target-dir "${MAGCAL_CARGO_TARGET_DIR}"
          ${MAGCAL_CARGO_FLAGS}
          -- "-Clink-arg=-Wl,-soname,${MAGCAL_SONAME}"
  COMMAND "${CMAKE_COMMAND}" -E copy_if_different
          "${_magcal_cargo_out}/libmagcal.so" "${_magcal_stage}/${MAGCAL_SHARED_FILE}"
  COMMAND "${CMAKE_COMMAND}" -E copy_if_different
          "${_magcal_cargo_out}/libmagcal.a" "${_magcal_stage}/libmagcal.a"
  BYPRODUCTS "${_magcal_cargo_out}/libmagcal.so" "${_magcal_cargo_out}/libmagcal.a"
  WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
  COMMENT "cargo rustc --lib --features capi (${_magcal_profile} profile) ${_magcal_target_args}"
  USES_TERMINAL
  VERBATIM)
add_custom_target(magcal_cargo ALL
  DEPENDS "${_magcal_stage}/${MAGCAL_SHARED_FILE}" "${_magcal_stage}/libmagcal.a" "${_magcal_always}")

# Build-tree targets (add_subdirectory, FetchContent): the same names and
# properties as the installed package's.
add_library(magcal_shared SHARED IMPORTED GLOBAL)
set_target_properties(magcal_shared PROPERTIES
  IMPORTED_LOCATION "${_magcal_stage}/${MAGCAL_SHARED_FILE}"
  IMPORTED_SONAME "${MAGCAL_SONAME}"
  INTERFACE_INCLUDE_DIRECTORIES "${CMAKE_CURRENT_SOURCE_DIR}/include")
add_dependencies(magcal_shared magcal_cargo)
add_library(magcal::magcal ALIAS magcal_shared)

add_library(magcal_static STATIC IMPORTED GLOBAL)
set_target_properties(magcal_static PROPERTIES
  IMPORTED_LOCATION "${_magcal_stage}/libmagcal.a"
  IMPORTED_LINK_INTERFACE_LANGUAGES C
  INTERFACE_INCLUDE_DIRECTORIES "${CMAKE_CURRENT_SOURCE_DIR}/include"
  INTERFACE_LINK_LIBRARIES "${_magcal_native_libs}")
add_dependencies(magcal_static magcal_cargo)
add_library(magcal::magcal_static ALIAS magcal_static)

# --- install ---------------------------------------------------------------

if(MAGCAL_INSTALL)
  # lib/, not lib64/ or a multiarch directory, unless asked for.
  if(NOT DEFINED CMAKE_INSTALL_LIBDIR)
    set(CMAKE_INSTALL_LIBDIR lib CACHE PATH "Object code libraries (lib)")
  endif()
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  set(_magcal_cmake_dir "${CMAKE_INSTALL_LIBDIR}/cmake/magcal")

  # Runtime: what a program linked against the library needs to run. The
  # symlinks are installed as symlinks.
  install(PROGRAMS "${_magcal_stage}/${MAGCAL_SHARED_FILE}"
    DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT Runtime)
  install(FILES "${_magcal_stage}/${MAGCAL_SONAME}"
    DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT Runtime)
  # Development: what building against it needs.
  install(FILES "${_magcal_stage}/libmagcal.so" "${_magcal_stage}/libmagcal.a"
    DESTINATION "${CMAKE_INSTALL_LIBDIR}" COMPONENT Development)
  install(FILES include/magcal.h DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}" COMPONENT Development)
  # The C++ wrapper, if the tree has it when installing.
  install(FILES include/magcal.hpp DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
    COMPONENT Development OPTIONAL)
  # Licenses: MIT OR Apache-2.0, both texts.
  install(FILES LICENSE-MIT LICENSE-APACHE
    DESTINATION "${CMAKE_INSTALL_DATAROOTDIR}/licenses/magcal" COMPONENT Licenses)

  # pkg-config: prefix relative to the .pc file's own directory.
  if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}" OR IS_ABSOLUTE "${CMAKE_INSTALL_INCLUDEDIR}")
    message(WARNING "magcal: an absolute CMAKE_INSTALL_LIBDIR or CMAKE_INSTALL_INCLUDEDIR "
      "makes magcal.pc hold absolute paths (not relocatable)")
    set(MAGCAL_PC_PREFIX "${CMAKE_INSTALL_PREFIX}")
    set(MAGCAL_PC_LIBDIR "${CMAKE_INSTALL_FULL_LIBDIR}")
    set(MAGCAL_PC_INCLUDEDIR "${CMAKE_INSTALL_FULL_INCLUDEDIR}")
  else()
    file(RELATIVE_PATH _magcal_up "/magcal/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/magcal")
    string(REGEX REPLACE "/$" "" _magcal_up "${_magcal_up}")
    set(MAGCAL_PC_PREFIX "\${pcfiledir}/${_magcal_up}")
    set(MAGCAL_PC_LIBDIR "\${prefix}/${CMAKE_INSTALL_LIBDIR}")
    set(MAGCAL_PC_INCLUDEDIR "\${prefix}/${CMAKE_INSTALL_INCLUDEDIR}")
  endif()
  configure_file(cmake/magcal.pc.in "${CMAKE_CURRENT_BINARY_DIR}/magcal.pc" @ONLY)
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/magcal.pc"
    DESTINATION "${CMAKE_INSTALL_LIBDIR}/pkgconfig" COMPONENT Development)

  # The CMake package: paths relative to magcalConfig.cmake's directory.
  configure_package_config_file(cmake/magcalConfig.cmake.in
    "${CMAKE_CURRENT_BINARY_DIR}/magcalConfig.cmake"
    INSTALL_DESTINATION "${_magcal_cmake_dir}"
    PATH_VARS CMAKE_INSTALL_LIBDIR CMAKE_INSTALL_INCLUDEDIR)
  # The SONAME's rule: 0.2 accepts 0.2.x only (0.x minor versions may break
  # the ABI); from 1.0, the same major version.
  write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/magcalConfigVersion.cmake"
    VERSION "${PROJECT_VERSION}"
    COMPATIBILITY ${_magcal_compatibility})
  install(FILES
    "${CMAKE_CURRENT_BINARY_DIR}/magcalConfig.cmake"
    "${CMAKE_CURRENT_BINARY_DIR}/magcalConfigVersion.cmake"
    DESTINATION "${_magcal_cmake_dir}" COMPONENT Development)
endif()

# --- tests -----------------------------------------------------------------

# The C and C++ test programs and examples, run by `ctest` (top level only:
# a project embedding magcal does not get them).
if(_magcal_top_level)
  include(CTest)
endif()
if(_magcal_top_level AND BUILD_TESTING)
  enable_language(CXX)
  find_package(Threads REQUIRED)
  set(_magcal_test_dir "${CMAKE_CURRENT_BINARY_DIR}/test-scratch")
  file(MAKE_DIRECTORY "${_magcal_test_dir}")
  # name, source, C or C++ standard, and the argument: a scratch directory,
  # or the path of the model file the example writes.
  foreach(_magcal_test
      "c_api|tests/c/test_api.c|DIR"
      "c_workflow|examples/c/workflow.c|${_magcal_test_dir}/c_workflow_model.json"
      "cpp_wrapper|tests/cpp/test_wrapper.cpp|DIR"
      "cpp_workflow|examples/cpp/workflow.cpp|${_magcal_test_dir}/cpp_workflow_model.json")
    string(REPLACE "|" ";" _magcal_test "${_magcal_test}")
    list(GET _magcal_test 0 _magcal_name)
    list(GET _magcal_test 1 _magcal_source)
    list(GET _magcal_test 2 _magcal_arg)
    if(_magcal_arg STREQUAL "DIR")
      set(_magcal_arg "${_magcal_test_dir}/${_magcal_name}")
      file(MAKE_DIRECTORY "${_magcal_arg}")
    endif()
    add_executable(magcal_test_${_magcal_name} "${_magcal_source}")
    target_link_libraries(magcal_test_${_magcal_name} PRIVATE magcal::magcal Threads::Threads)
    if(_magcal_source MATCHES "\\.cpp$")
      set_target_properties(magcal_test_${_magcal_name} PROPERTIES
        CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
    else()
      set_target_properties(magcal_test_${_magcal_name} PROPERTIES
        C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
      target_link_libraries(magcal_test_${_magcal_name} PRIVATE m)
    endif()
    add_test(NAME magcal_${_magcal_name} COMMAND magcal_test_${_magcal_name} "${_magcal_arg}")
  endforeach()
endif()
