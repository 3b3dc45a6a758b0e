# c3_comms: the hand-frame types, the validator and the mailboxes the RT side uses. RT flags:
# no exceptions, no RTTI, no allocation on the read paths.
c3_module(comms RT
  SOURCES
    src/hand_frame.cpp
    src/validator.cpp
    src/mailbox.cpp
    src/shm_mailbox.cpp
  PUBLIC c3::core c3::kin)

# c3_comms_io: the host-side inputs (Leap WebSocket client, recordings, UDP, the threaded
# sources and their spec strings). Exceptions allowed inside (nlohmann-json, Boost.Beast);
# never linked into an RT path. Debian packages: nlohmann-json3-dev, libboost-dev,
# libsodium-dev, zlib1g-dev.
# nlohmann_json: found in cmake/C3Dependencies.cmake
find_package(Boost 1.74 REQUIRED GLOBAL)
find_package(ZLIB REQUIRED GLOBAL)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET GLOBAL libsodium)

c3_module(comms_io HOST
  SOURCES
    src/io/leap_json.cpp
    src/io/recording.cpp
    src/io/frame_recorder.cpp
    src/io/udp.cpp
    src/io/input_source.cpp
    src/io/replay_source.cpp
    src/io/leap_client.cpp
    src/io/net_sources.cpp
    src/io/source_spec.cpp
    src/dds/dds_config.cpp
  PUBLIC c3::comms PkgConfig::SODIUM Threads::Threads
  PRIVATE nlohmann_json::nlohmann_json Boost::headers ZLIB::ZLIB
          c3::app)  # safe_file.hpp: the recorder's and the loader's files (ADR 0108)

# g++ 12 refuses std::atomic_thread_fence under -fsanitize=thread (-Wtsan); Boost.Asio uses
# fences in its handler invocation. Our io_contexts run on one thread each, so nothing
# relies on those fences for synchronisation: downgrade the diagnostic for Asio users only.
if("thread" IN_LIST C3_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set(C3_ASIO_TSAN_FLAGS -Wno-tsan CACHE INTERNAL "")
  target_compile_options(c3_comms_io PRIVATE ${C3_ASIO_TSAN_FLAGS})
endif()

# c3_dds: ROS 2 over DDS (comms/dds, docs/dds.md): the state publisher and the dds: input.
# Eclipse Cyclone DDS from Debian (cyclonedds-dev; idlc from cyclonedds-tools). The ROS 2
# message types are generated from idl/ros2_messages.idl (final extensibility = plain CDR,
# as rmw_cyclonedds_cpp; no XTypes type information, so matching is by type name as with
# ROS 2). Host code, never on an RT path. (dds_config.cpp, the dds.* keys and the ROS 2
# name rules, is in c3_comms_io: a build without DDS still knows and refuses the keys.)
if(C3_WITH_DDS)
  find_package(CycloneDDS REQUIRED GLOBAL)
  idlc_generate(TARGET c3_ros2_idl FILES idl/ros2_messages.idl DEFAULT_EXTENSIBILITY final
                NO_TYPE_INFO)
  # The generated C is compiled once, here, without the project's warnings (not our code).
  add_library(c3_ros2_msgs STATIC)
  target_link_libraries(c3_ros2_msgs PRIVATE c3_ros2_idl PUBLIC CycloneDDS::ddsc)
  target_include_directories(c3_ros2_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
  c3_module(dds HOST
    SOURCES
      src/dds/dds_bridge.cpp
      src/dds/dds_source.cpp
    PUBLIC c3::comms_io
    PRIVATE c3_ros2_msgs CycloneDDS::ddsc)
endif()

if(C3_FUZZ)
  # Coverage instrumentation for the parsers the fuzz targets drive (tests/comms/).
  target_compile_options(c3_comms PRIVATE -fsanitize=fuzzer-no-link)
  target_compile_options(c3_comms_io PRIVATE -fsanitize=fuzzer-no-link)
endif()
