# A separate project that knows only the install prefix of magcal:
#
#   cmake -S tests/cmake_consumer -B build-consumer -DCMAKE_PREFIX_PATH=<prefix>
#   cmake --build build-consumer && build-consumer/consumer_shared && build-consumer/consumer_static
#
# tests/install.rs builds and runs it (against the prefix and a copy of it)
# and configures it with MAGCAL_REQUIRED_VERSION=1.0, which must fail.
cmake_minimum_required(VERSION 3.16)
project(magcal_cmake_consumer LANGUAGES C)

set(MAGCAL_REQUIRED_VERSION 0.2 CACHE STRING "The version asked of find_package(magcal)")
find_package(magcal ${MAGCAL_REQUIRED_VERSION} CONFIG REQUIRED)
message(STATUS "found magcal ${magcal_VERSION} in ${magcal_DIR}")

foreach(target IN ITEMS magcal::magcal magcal::magcal_static)
  if(NOT TARGET ${target})
    message(FATAL_ERROR "magcalConfig.cmake defines no ${target}")
  endif()
endforeach()

add_executable(consumer_shared main.c)
target_link_libraries(consumer_shared PRIVATE magcal::magcal m)

add_executable(consumer_static main.c)
target_link_libraries(consumer_static PRIVATE magcal::magcal_static m)

foreach(exe IN ITEMS consumer_shared consumer_static)
  set_target_properties(${exe} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(${exe} PRIVATE -Wall -Wextra -Werror -pedantic)
endforeach()
