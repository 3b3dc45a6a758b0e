# Deployment package (docs/deploy.md, ADR 0048): what `cmake --install` puts on the
# controller PC, and a Debian package of it made by CPack:
#   cmake --preset rt-x86_64 && cmake --build --preset rt-x86_64 && cpack --preset rt-x86_64
# The rt-x86_64 preset installs into /usr, so the config lands in /etc/c3 and the unit in
# /usr/lib/systemd/system. Runtime dependencies come from dpkg-shlibdeps.

install(FILES
          ${PROJECT_SOURCE_DIR}/docs/deploy.md ${PROJECT_SOURCE_DIR}/docs/operator.md
          ${PROJECT_SOURCE_DIR}/docs/config.md ${PROJECT_SOURCE_DIR}/docs/safety.md
          ${PROJECT_SOURCE_DIR}/docs/canopen.md ${PROJECT_SOURCE_DIR}/docs/inputs.md
          ${PROJECT_SOURCE_DIR}/docs/realtime.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The bundled recordings, so the controller can be tried without a device
# (c3-leap-replay, c3-teleop --input replay:...), with their licence.
install(FILES
          ${PROJECT_SOURCE_DIR}/data/three-claps.v6.jsonl.gz
          ${PROJECT_SOURCE_DIR}/data/rollAndPitchWithEntry.v6.jsonl.gz
          ${PROJECT_SOURCE_DIR}/data/README.md ${PROJECT_SOURCE_DIR}/data/NOTICE
          ${PROJECT_SOURCE_DIR}/data/LICENSE-Apache-2.0
        DESTINATION ${CMAKE_INSTALL_DATADIR}/c3-teleop/recordings)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME c3-teleop)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "C3 teleoperation maintainers <c3-teleop@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Hard real-time dual-arm teleoperation controller for the Epson C3")
# CPack indents each continuation line of the long description itself.
string(CONCAT CPACK_DEBIAN_PACKAGE_DESCRIPTION
       "Drives the two 6-axis arms of a ceiling-mounted Epson C3 from an operator's palms\n"
       "tracked by a Leap Motion: closed-form IK, cubic interpolation and a safety\n"
       "supervisor in a 100 us SCHED_FIFO task, CiA 402 drives over SocketCAN. Includes\n"
       "c3-ctl, c3-jitter, c3-kin, c3-fake-drive, c3-leap-replay, c3-leap-bridge and a\n"
       "systemd unit.")
set(CPACK_PACKAGING_INSTALL_PREFIX ${CMAKE_INSTALL_PREFIX})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS
    "can-utils, rt-tests, python3-matplotlib, python3-numpy, libjs-three")
# The config and the service options are the site's: dpkg keeps local edits on upgrade.
set(_c3_deb ${PROJECT_BINARY_DIR}/deb)
file(WRITE ${_c3_deb}/conffiles
     "${CMAKE_INSTALL_FULL_SYSCONFDIR}/c3/teleop.toml\n"
     "${CMAKE_INSTALL_FULL_SYSCONFDIR}/default/c3-teleop\n")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${_c3_deb}/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
