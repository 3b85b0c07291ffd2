# aro_rl: SAC in LibTorch. LibTorch is linked PRIVATE and included only by
# sac_agent.cc and torchscript_export.cc; protobuf (TensorBoard's event
# schema) only by event_file.cc. Every header here is torch- and protobuf-free.
find_package(Torch REQUIRED)
find_package(Protobuf 3.21 REQUIRED)
# oneDNN (Debian libdnnl-dev, the library LibTorch itself links): bf16 products
find_package(dnnl CONFIG REQUIRED)

# the generated code lands in build/core/rl/tb_event.pb.{h,cc}, included as
# "core/rl/tb_event.pb.h"
add_library(aro_tb_proto STATIC tb_event.proto)
protobuf_generate(TARGET aro_tb_proto LANGUAGE cpp PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(aro_tb_proto PUBLIC ${CMAKE_BINARY_DIR})
target_link_libraries(aro_tb_proto PUBLIC protobuf::libprotobuf)
# the same schema for Python (tests/rl/read_event_files.py reads the files
# with python3-protobuf): build/core/rl/tb_event_pb2.py
protobuf_generate(LANGUAGE python OUT_VAR ARO_TB_PROTO_PY PROTOS tb_event.proto
                  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
add_custom_target(aro_tb_proto_py ALL DEPENDS ${ARO_TB_PROTO_PY})

add_library(aro_rl STATIC
  sac_config.cc
  bf16_matmul.cc
  relabel.cc
  replay_buffer.cc
  sac_agent.cc
  policy.cc
  event_file.cc
  torchscript_export.cc
  trainer.cc
)
target_include_directories(aro_rl PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(aro_rl PUBLIC aro_common aro_protocol aro_sim nlohmann_json::nlohmann_json
                      PRIVATE torch aro_tb_proto DNNL::dnnl ${CMAKE_DL_LIBS})
target_compile_options(aro_rl PRIVATE -Wall -Wextra)
