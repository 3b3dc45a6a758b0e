# The real-kernel SocketCAN test (label vm): Debian's kernel under qemu with vcan, the
# master against 12 fake drives inside the guest (run_vm_test.sh says how). It builds its
# own sanitizer-free static guest binaries in build/<preset>/vm-guest and leaves the
# console and the candump logs of the run in build/<preset>/vm/. Exit 77 (skipped, with the
# slip figures) when the host was too slow for the guest twice in a row; a controller that
# misbehaves fails. The clang test preset excludes this label; dev runs it.
add_test(NAME vm_socketcan
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_vm_test.sh ${CMAKE_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR}/vm-guest ${CMAKE_BINARY_DIR}/vm)
# No COST: it builds its static guest binaries itself, and started first (beside the
# heaviest tests) that build alone took 720 s in CI. RUN_SERIAL: ctest runs it alone. Beside
# the sanitizer tests and headless Chromium, the emulated guest ran 13 times slower (37 s
# alone, past qemu's 300 s beside them, with the CTest cost data of an earlier run placing
# it first), and the session's 60 s waits for a state ran out on a controller doing right.
set_tests_properties(vm_socketcan PROPERTIES LABELS "vm" TIMEOUT 1800 RESOURCE_LOCK vm_guest
                                            SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
