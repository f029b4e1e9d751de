# Install layout and the Debian package.
#
#   <prefix>/bin/calibd, calibctl
#   <prefix>/lib/systemd/system/calibd.service, calibd.socket
#   <prefix>/lib/sysusers.d/calibd.conf, <prefix>/lib/tmpfiles.d/calibd.conf
#   /etc/calibd/calibd.yaml (where calibd looks by default, whatever the prefix)
#
# Package with: cmake -DCMAKE_INSTALL_PREFIX=/usr ...; cpack -G DEB
# The package installs under the configured prefix (the unit's ExecStart names it).

set(CALIBD_CONFIG_FILE /etc/calibd/calibd.yaml)
set(CALIBD_UNITDIR lib/systemd/system)

# The unit as installed.
set(CALIBD_EXEC ${CMAKE_INSTALL_FULL_BINDIR}/calibd)
set(CALIBD_CONFIG ${CALIBD_CONFIG_FILE})
configure_file(${PROJECT_SOURCE_DIR}/systemd/calibd.service.in ${PROJECT_BINARY_DIR}/systemd/calibd.service @ONLY)

# A copy naming the built binary, for `systemd-analyze verify` in the tests
# (verify checks that ExecStart exists).
set(CALIBD_EXEC "$<TARGET_FILE:calibd>")
configure_file(${PROJECT_SOURCE_DIR}/systemd/calibd.service.in ${PROJECT_BINARY_DIR}/systemd-verify/calibd.service.gen @ONLY)
file(GENERATE OUTPUT ${PROJECT_BINARY_DIR}/systemd-verify/calibd.service
     INPUT ${PROJECT_BINARY_DIR}/systemd-verify/calibd.service.gen)
configure_file(${PROJECT_SOURCE_DIR}/systemd/calibd.socket ${PROJECT_BINARY_DIR}/systemd-verify/calibd.socket COPYONLY)

install(FILES ${PROJECT_BINARY_DIR}/systemd/calibd.service ${PROJECT_SOURCE_DIR}/systemd/calibd.socket
        DESTINATION ${CALIBD_UNITDIR})
install(FILES ${PROJECT_SOURCE_DIR}/systemd/calibd.sysusers DESTINATION lib/sysusers.d RENAME calibd.conf)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/calibd.tmpfiles DESTINATION lib/tmpfiles.d RENAME calibd.conf)
install(FILES ${PROJECT_SOURCE_DIR}/config/calibd.yaml DESTINATION /etc/calibd)

# Debian package maintainer scripts.
set(CALIBD_PKG_PREFIX ${CMAKE_INSTALL_PREFIX})
foreach(script postinst prerm postrm)
  configure_file(${PROJECT_SOURCE_DIR}/systemd/debian/${script}.in ${PROJECT_BINARY_DIR}/debian/${script} @ONLY
                 FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
endforeach()
file(WRITE ${PROJECT_BINARY_DIR}/debian/conffiles "${CALIBD_CONFIG_FILE}\n")

set(CPACK_PACKAGE_NAME calibd)
set(CPACK_PACKAGE_VENDOR "calibd")
set(CPACK_PACKAGE_CONTACT "calibd maintainers <calibd@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX ${CMAKE_INSTALL_PREFIX})
set(CPACK_GENERATOR DEB)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Besides the shared libraries found by dpkg-shlibdeps: the maintainer scripts
# need deb-systemd-helper (init-system-helpers) and systemd-sysusers/tmpfiles.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "init-system-helpers (>= 1.50), systemd | systemd-standalone-sysusers")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "libcamera-ipa")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_BINARY_DIR}/debian/postinst ${PROJECT_BINARY_DIR}/debian/prerm ${PROJECT_BINARY_DIR}/debian/postrm
    ${PROJECT_BINARY_DIR}/debian/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
