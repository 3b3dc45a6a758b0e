# Executables. Each program has its own folder with a CMakeLists.txt; all land in
# build/<preset>/bin/. Folders are picked up in sorted order.
file(GLOB _c3_programs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT _c3_programs)
foreach(d IN LISTS _c3_programs)
  if(IS_DIRECTORY ${d} AND EXISTS ${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()

# `programs`: every executable of firmware/ (what goes onto the controller PC); CI builds
# it with the rt-x86_64 preset.
add_custom_target(programs)
get_property(_c3_dirs DIRECTORY PROPERTY SUBDIRECTORIES)
foreach(d IN LISTS _c3_dirs)
  get_property(_c3_targets DIRECTORY ${d} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t IN LISTS _c3_targets)
    get_target_property(_c3_type ${t} TYPE)
    if(_c3_type STREQUAL "EXECUTABLE")
      add_dependencies(programs ${t})
    endif()
  endforeach()
endforeach()
