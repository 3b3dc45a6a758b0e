# Format and static-analysis targets:
#   cmake --build --preset dev --target format        rewrite sources with clang-format
#   cmake --build --preset dev --target format-check  fail if any source is not formatted
#   cmake --build --preset dev --target tidy          clang-tidy on the product code
#                                                     (scripts/tidy.sh; CI runs it)
find_program(C3_CLANG_FORMAT NAMES clang-format-14 clang-format)
find_program(C3_CLANG_TIDY NAMES clang-tidy-14 clang-tidy)
find_program(C3_RUN_CLANG_TIDY NAMES run-clang-tidy-14 run-clang-tidy)
find_program(C3_BASH NAMES bash)

set(_c3_fmt_dirs kin rt hal comms firmware tests)
set(_c3_fmt_globs "")
foreach(d IN LISTS _c3_fmt_dirs)
  list(APPEND _c3_fmt_globs ${CMAKE_SOURCE_DIR}/${d}/*.cpp ${CMAKE_SOURCE_DIR}/${d}/*.hpp)
endforeach()

if(C3_CLANG_FORMAT)
  add_custom_target(format
    COMMAND ${CMAKE_COMMAND} -DCLANG_FORMAT=${C3_CLANG_FORMAT} -DMODE=fix
            -DROOT=${CMAKE_SOURCE_DIR} -P ${CMAKE_SOURCE_DIR}/cmake/C3Format.cmake
    COMMENT "clang-format: rewriting sources" VERBATIM)
  add_custom_target(format-check
    COMMAND ${CMAKE_COMMAND} -DCLANG_FORMAT=${C3_CLANG_FORMAT} -DMODE=check
            -DROOT=${CMAKE_SOURCE_DIR} -P ${CMAKE_SOURCE_DIR}/cmake/C3Format.cmake
    COMMENT "clang-format: checking sources" VERBATIM)
endif()

if(C3_RUN_CLANG_TIDY AND C3_CLANG_TIDY AND C3_BASH)
  # kin, rt, hal, comms and firmware with every product header (.clang-tidy); not tests.
  add_custom_target(tidy
    COMMAND ${C3_BASH} ${CMAKE_SOURCE_DIR}/scripts/tidy.sh ${CMAKE_BINARY_DIR}
    COMMENT "clang-tidy on kin, rt, hal, comms, firmware" VERBATIM USES_TERMINAL)
endif()
