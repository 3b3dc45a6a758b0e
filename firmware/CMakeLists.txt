# Executables. Each program has its own folder; all land in build/<preset>/bin/.
add_subdirectory(c3-rtcheck)
