# gtgen::proto — the one target holding generated protobuf/gRPC code and the
# proto <-> core conversions (STYLE.md §1, §6). Only this folder runs protoc.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
# server/ and worker/ link these too; imported targets are directory-scoped.
foreach(t gRPC::grpc++ gRPC::grpc++_reflection gRPC::grpc protobuf::libprotobuf)
  if(TARGET ${t})
    set_target_properties(${t} PROPERTIES IMPORTED_GLOBAL TRUE)
  endif()
endforeach()

if(TARGET gRPC::grpc_cpp_plugin)
  set(GTGEN_GRPC_CPP_PLUGIN $<TARGET_FILE:gRPC::grpc_cpp_plugin>)
else()
  find_program(GTGEN_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
endif()
if(TARGET protobuf::protoc)
  set(GTGEN_PROTOC $<TARGET_FILE:protobuf::protoc>)
else()
  set(GTGEN_PROTOC ${Protobuf_PROTOC_EXECUTABLE})
endif()

set(GTGEN_PROTO_SRC ${CMAKE_CURRENT_SOURCE_DIR}/gtgen.proto)
set(GTGEN_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(GTGEN_PROTO_GENERATED
    ${GTGEN_PROTO_OUT}/proto/gtgen.pb.cc ${GTGEN_PROTO_OUT}/proto/gtgen.pb.h
    ${GTGEN_PROTO_OUT}/proto/gtgen.grpc.pb.cc ${GTGEN_PROTO_OUT}/proto/gtgen.grpc.pb.h)
file(MAKE_DIRECTORY ${GTGEN_PROTO_OUT})
add_custom_command(
  OUTPUT ${GTGEN_PROTO_GENERATED}
  COMMAND ${GTGEN_PROTOC}
          --proto_path=${PROJECT_SOURCE_DIR}
          --cpp_out=${GTGEN_PROTO_OUT}
          --grpc_out=${GTGEN_PROTO_OUT}
          --plugin=protoc-gen-grpc=${GTGEN_GRPC_CPP_PLUGIN}
          ${GTGEN_PROTO_SRC}
  DEPENDS ${GTGEN_PROTO_SRC}
  COMMENT "protoc: proto/gtgen.proto"
  VERBATIM)

add_library(gtgen_proto ${GTGEN_PROTO_GENERATED} conversion.cc transport.cc)
add_library(gtgen::proto ALIAS gtgen_proto)
target_compile_features(gtgen_proto PUBLIC cxx_std_17)
# Generated code is included as "proto/gtgen.pb.h".
target_include_directories(gtgen_proto PUBLIC ${PROJECT_SOURCE_DIR} ${GTGEN_PROTO_OUT})
target_link_libraries(gtgen_proto
  PUBLIC gRPC::grpc++ protobuf::libprotobuf absl::status absl::statusor absl::strings
         nlohmann_json::nlohmann_json gtgen::core
  PRIVATE gtgen::log)
# The generated sources are not ours to warn about.
set_source_files_properties(${GTGEN_PROTO_GENERATED} PROPERTIES COMPILE_OPTIONS "-w")

gtgen_add_test(NAME proto_conversion_test SOURCES conversion_test.cc LABELS unit DEPS gtgen::proto)
gtgen_add_test(NAME proto_transport_test SOURCES transport_test.cc LABELS unit DEPS gtgen::proto)
