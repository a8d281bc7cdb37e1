# The serving edge (src/serve): command interpreter, TCP console, web dashboard, rendered panels.
# It depends on the core (pvm_train and below), never the reverse: the trainer only knows TrainHook.
# Debian's libcpp-httplib-dev ships the header and a compiled library (pkg-config cpp-httplib).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pvm_area(serve pvm_train PkgConfig::HTTPLIB)
target_link_libraries(pvm PRIVATE pvm_serve)
# tests/integration/serve_cli.cpp talks HTTP to the dashboard; test_integration is defined after this
# file is included, so it is linked at the end of the directory.
function(pvm_serve_link_integration_tests)
  if(TARGET test_integration)
    target_link_libraries(test_integration PRIVATE PkgConfig::HTTPLIB)
  endif()
endfunction()
cmake_language(DEFER CALL pvm_serve_link_integration_tests)

# Browser test of the dashboard (tests/browser): Debian's chromium driven by playwright-core from npm,
# installed into the build folder on first run; skipped (exit 77) only without node/npm/chromium/registry.
# The screenshot is kept as build/dashboard_screenshot.png (a CI artifact).
enable_testing()
add_test(NAME browser.Dashboard
         COMMAND ${CMAKE_SOURCE_DIR}/tests/browser/run_dashboard_test.sh $<TARGET_FILE:pvm> ${CMAKE_SOURCE_DIR}
                 ${CMAKE_BINARY_DIR})
set_tests_properties(browser.Dashboard PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
