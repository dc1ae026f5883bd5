# A project that builds magcal from its source tree, with add_subdirectory()
# (default) or FetchContent (-DMAGCAL_VIA_FETCHCONTENT=ON), and links the
# targets magcal::magcal and magcal::magcal_static. tests/install.rs builds
# and runs it both ways.
cmake_minimum_required(VERSION 3.16)
project(magcal_subdir_consumer LANGUAGES C)

get_filename_component(_repo "${CMAKE_CURRENT_LIST_DIR}/../.." ABSOLUTE)
set(MAGCAL_SOURCE_DIR "${_repo}" CACHE PATH "The magcal source tree")
option(MAGCAL_VIA_FETCHCONTENT "Bring magcal in with FetchContent instead of add_subdirectory" OFF)

if(MAGCAL_VIA_FETCHCONTENT)
  include(FetchContent)
  # A real project gives GIT_REPOSITORY and GIT_TAG (or URL) instead.
  FetchContent_Declare(magcal SOURCE_DIR "${MAGCAL_SOURCE_DIR}")
  FetchContent_MakeAvailable(magcal)
else()
  add_subdirectory("${MAGCAL_SOURCE_DIR}" magcal)
endif()

foreach(target IN ITEMS magcal::magcal magcal::magcal_static)
  get_target_property(_aliased ${target} ALIASED_TARGET)
  if(NOT _aliased)
    message(FATAL_ERROR "${target} is not an alias target")
  endif()
endforeach()

add_executable(consumer_shared ../cmake_consumer/main.c)
target_link_libraries(consumer_shared PRIVATE magcal::magcal m)

add_executable(consumer_static ../cmake_consumer/main.c)
target_link_libraries(consumer_static PRIVATE magcal::magcal_static m)

foreach(exe IN ITEMS consumer_shared consumer_static)
  set_target_properties(${exe} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(${exe} PRIVATE -Wall -Wextra -Werror -pedantic)
endforeach()
