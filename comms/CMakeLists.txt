# c3_comms: the hand-frame types and hand-offs the RT side uses. RT flags.
# (Parsers and network clients that need exceptions go into a separate host target.)
add_library(c3_comms STATIC
  src/hand_frame.cpp
)
add_library(c3::comms ALIAS c3_comms)
target_include_directories(c3_comms PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_comms PUBLIC c3::core)
c3_rt_target(c3_comms)
