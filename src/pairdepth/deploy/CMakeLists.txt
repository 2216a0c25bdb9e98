# Shipping a trained model: the ONNX exporter (LibTorch for the weights, Debian's libonnx
# for the graph and its checker) and the second runtime that validates it (OpenCV DNN).
# The only library that links libonnx.
pairdepth_add_library(NAME deploy SRCS onnx_graph.cc onnx_runtime.cc onnx_export.cc export_check.cc
  DEPS pairdepth_infer pairdepth_dataset pairdepth_io pairdepth_util opencv_core opencv_dnn onnx_proto)
target_link_libraries(pairdepth_deploy PRIVATE pairdepth_nn torch onnx)
target_compile_definitions(pairdepth_deploy PRIVATE PAIRDEPTH_VERSION="${PROJECT_VERSION}")

pairdepth_add_test(FOLDER deploy NAME onnx_graph_test SRCS onnx_graph_test.cc
  DEPS pairdepth_deploy opencv_dnn)
pairdepth_add_test(FOLDER deploy NAME onnx_export_test SRCS onnx_export_test.cc
  DEPS pairdepth_deploy pairdepth_nn pairdepth_infer pairdepth_sim torch)
