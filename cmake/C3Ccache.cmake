# Compiles through ccache where it is installed (scripts/setup.sh installs it), so that a
# rebuild of unchanged sources is a cache hit: in this clone, and in a fresh clone on the same
# machine (CI builds one from scratch after every session; issue 28 item 5).
#
#   CCACHE_BASEDIR = the source tree: absolute paths under it are hashed as relative ones,
#                    so two clones of the tree share their entries.
#   CCACHE_NOHASHDIR: the build directory is not part of the key either (it only changes the
#                    debug info's compilation directory, which a cached object then keeps).
#   CCACHE_NODIRECT: preprocessor mode only. Direct mode looks up an entry by the paths of
#                    the headers the first compile read; with clones on one machine those can
#                    be another clone's headers, and a hit would be checked against them
#                    instead of this tree's. The preprocessed text is this tree's, always.
#
# -DC3_CCACHE=OFF, or a CMAKE_<LANG>_COMPILER_LAUNCHER of one's own, leaves it out.
option(C3_CCACHE "Compile through ccache when it is installed" ON)
if(C3_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER AND NOT CMAKE_C_COMPILER_LAUNCHER)
  find_program(C3_CCACHE_PROGRAM ccache)
  if(C3_CCACHE_PROGRAM)
    set(_c3_launcher ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR}
        CCACHE_NOHASHDIR=1 CCACHE_NODIRECT=1 ${C3_CCACHE_PROGRAM})
    set(CMAKE_C_COMPILER_LAUNCHER ${_c3_launcher})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${_c3_launcher})
    message(STATUS "ccache: ${C3_CCACHE_PROGRAM} (base ${CMAKE_SOURCE_DIR})")
  endif()
endif()
