# Executables. Each program has its own folder with a CMakeLists.txt; all land in
# build/<preset>/bin/. Folders are picked up in sorted order.
file(GLOB _c3_programs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT _c3_programs)
foreach(d IN LISTS _c3_programs)
  if(IS_DIRECTORY ${d} AND EXISTS ${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()
