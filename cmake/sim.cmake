# The virtual world (src/sim): MuJoCo 2.2.2 rendered headless through OSMesa, the one GL platform
# library it uses (no libGL/GLX/EGL). OSMesa is opened with dlopen at the first GL context (render.cpp),
# not linked, so that processes which never render do not load LLVM. Included by CMakeLists.txt after the pvm executable is defined.
find_path(MUJOCO_INCLUDE_DIR mujoco/mujoco.h PATHS /usr/include /usr/local/include)
find_library(MUJOCO_LIBRARY NAMES mujoco)
find_path(OSMESA_INCLUDE_DIR GL/osmesa.h)
find_library(OSMESA_LIBRARY NAMES OSMesa)
if(NOT MUJOCO_INCLUDE_DIR OR NOT MUJOCO_LIBRARY)
  message(FATAL_ERROR "MuJoCo not found (mujoco/mujoco.h, libmujoco.so) — install libmujoco-dev: scripts/install-deps.sh")
endif()
if(NOT OSMESA_INCLUDE_DIR OR NOT OSMESA_LIBRARY)
  message(FATAL_ERROR "OSMesa not found (GL/osmesa.h, libOSMesa.so) — install libosmesa6-dev: scripts/install-deps.sh")
endif()
pvm_area(sim pvm_train ${MUJOCO_LIBRARY} ${CMAKE_DL_LIBS})
target_include_directories(pvm_sim PUBLIC ${MUJOCO_INCLUDE_DIR} ${OSMESA_INCLUDE_DIR})
target_link_libraries(pvm PRIVATE pvm_sim)
