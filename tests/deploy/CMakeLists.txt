# The deployment (docs/deploy.md): `cmake --install` of this build into a scratch root, the
# installed config, unit and options file checked, then CPack's Debian package.
add_test(NAME test_deploy_install
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${CMAKE_BINARY_DIR}
                 ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_SYSCONFDIR}
                 ${CMAKE_INSTALL_PREFIX})
set_tests_properties(test_deploy_install PROPERTIES LABELS integration TIMEOUT 600)
