# Applies C3_SANITIZE to every target of the build (libraries, tests, executables),
# because mixing instrumented and plain code gives false reports (TSan) or misses (ASan).
if(C3_SANITIZE)
  foreach(s IN LISTS C3_SANITIZE)
    add_compile_options(-fsanitize=${s})
    add_link_options(-fsanitize=${s})
  endforeach()
  add_compile_options(-fno-omit-frame-pointer)
  if("undefined" IN_LIST C3_SANITIZE)
    # A UB report must fail the test, not scroll by.
    add_compile_options(-fno-sanitize-recover=undefined)
    # The RT libraries are built with -fno-rtti, so they emit no typeinfo for UBSan's vptr
    # check to use: code that calls into their polymorphic classes would fail to link.
    add_compile_options(-fno-sanitize=vptr)
  endif()
  if("thread" IN_LIST C3_SANITIZE)
    add_compile_definitions(C3_TSAN=1)
  endif()
  if("address" IN_LIST C3_SANITIZE)
    add_compile_definitions(C3_ASAN=1)
  endif()
endif()
