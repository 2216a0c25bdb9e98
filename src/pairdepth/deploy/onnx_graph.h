#pragma once
// Building, checking and rewriting ONNX models with Debian's libonnx (the protobuf classes
// and onnx::checker), without Python and without LibTorch.
//
// OnnxGraphBuilder writes a graph node by node: every node gets a unique output name, every
// weight becomes an initializer (FLOAT, or FLOAT16 for a half-precision export), and small
// constants (shapes, scalars) are shared. The exporter (onnx_export.h) builds pairdepth's
// networks with it from their weights and model.json; nothing is traced.
//
// Two rewrites serve runtimes with fewer features than the standard, OpenCV DNN 4.6 (the
// second runtime that validates every export, onnx_runtime.h) above all:
//  - SpecializeInputShapes pins a dynamic model's input sizes and folds the shape
//    arithmetic (Shape, Slice, Gather, Concat, Range, Cast and integer/float arithmetic
//    over small 1-D tensors) into initializers. OpenCV 4.6 evaluates Shape at import but
//    not Add/Div/Mul on the result ("ERROR during processing node ... [Add]"), so it can
//    run a dynamic graph only once that arithmetic is constant.
//  - WidenFloat16 turns FLOAT16 initializers into FLOAT and casts to FLOAT16 into casts to
//    FLOAT: OpenCV 4.6 cannot read FLOAT16 tensors at all ("Unsupported data type:
//    FLOAT16 in function 'getMatFromTensor'"). The widened graph computes in FP32 with the
//    FP16-rounded weights, so it measures the weights' rounding, not FP16 arithmetic.
// Neither rewrite changes what a standard runtime computes for those sizes.

#include <onnx/onnx_pb.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <variant>
#include <vector>

namespace pairdepth {

// A tensor dimension of a graph input or output: a fixed size, or a named symbolic one.
struct OnnxDim {
  int64_t size = -1;                               // >= 0: fixed
  std::string param;                               // else this name ("N", "H", ...)
  OnnxDim(int64_t s) : size(s) {}                  // NOLINT: sizes read naturally in dim lists
  OnnxDim(const char* p) : param(p) {}             // NOLINT
  OnnxDim(std::string p) : param(std::move(p)) {}  // NOLINT
};

// A node attribute value.
using OnnxAttrValue = std::variant<int64_t, float, std::string, std::vector<int64_t>>;
struct OnnxAttr {
  std::string name;
  OnnxAttrValue value;
};

class OnnxGraphBuilder {
 public:
  explicit OnnxGraphBuilder(std::string graph_name);

  // Graph inputs and outputs; elem_type is an onnx::TensorProto_DataType (FLOAT, ...).
  const std::string& Input(const std::string& name, int elem_type, const std::vector<OnnxDim>& dims,
                           const std::string& doc);
  // Declares `tensor` (a node's output) as the graph output `name`, renaming the producing
  // node's output so that no Identity is needed (OpenCV DNN drops Identity layers).
  void Output(const std::string& tensor, const std::string& name, int elem_type,
              const std::vector<OnnxDim>& dims, const std::string& doc);

  // A weight: FLOAT, or FLOAT16 when `half` (rounded to nearest even). `dims` multiply to
  // values.size().
  std::string Weight(const std::string& name, const std::vector<float>& values,
                     const std::vector<int64_t>& dims, bool half = false);
  // Constants: a float tensor, one initializer per call (OpenCV DNN 4.6 rewrites some
  // constants in place, so float constants are never shared between nodes), and an INT64
  // vector (shared: shapes, pads, axes).
  std::string Float(const std::vector<float>& values, const std::vector<int64_t>& dims);
  std::string Scalar(float value) { return Float({value}, {1}); }
  std::string Int64(const std::vector<int64_t>& values);

  // A node with one output (returned) or several (`outputs` of them, returned by Nodes).
  std::string Node(const std::string& op, const std::vector<std::string>& inputs,
                   const std::vector<OnnxAttr>& attributes = {}, const std::string& hint = "");
  std::vector<std::string> Nodes(const std::string& op, const std::vector<std::string>& inputs,
                                 int outputs, const std::vector<OnnxAttr>& attributes = {},
                                 const std::string& hint = "");

  // The model: IR version 8, the default domain at `opset` (13-17), producer pairdepth.
  onnx::ModelProto Finish(int opset, const std::string& producer_version,
                          const std::map<std::string, std::string>& metadata,
                          const std::string& doc);

  onnx::GraphProto& graph() { return graph_; }

 private:
  std::string Unique(const std::string& hint);
  onnx::GraphProto graph_;
  std::map<std::string, int> used_;
  std::map<std::string, std::string> constants_;  // key -> initializer name
};

// onnx::checker::check_model, then strict shape inference with type checks over a copy
// (what the Python API's check_model(full_check=True) does). Throws InputError with the
// checker's message, prefixed by `what`.
void CheckOnnxModel(const onnx::ModelProto& model, const std::string& what);

// See the header comment. `shapes` maps graph input names to their sizes; inputs not named
// keep theirs (a symbolic dim left there stays symbolic). InputError when a size does not
// fit the input's rank or fixed dims.
onnx::ModelProto SpecializeInputShapes(const onnx::ModelProto& model,
                                       const std::map<std::string, std::vector<int64_t>>& shapes);
onnx::ModelProto WidenFloat16(const onnx::ModelProto& model);
// Whether any initializer is FLOAT16.
bool HasFloat16(const onnx::ModelProto& model);

// Reads a model file; InputError naming the file when it is missing or not an ONNX model.
onnx::ModelProto ReadOnnxModel(const std::filesystem::path& file);
// Writes it atomically (util/files.h WriteFileAtomic).
void WriteOnnxModel(const onnx::ModelProto& model, const std::filesystem::path& file,
                    bool overwrite);

// metadata_props as a map.
std::map<std::string, std::string> OnnxMetadata(const onnx::ModelProto& model);
// The dims of a graph input or output (-1 for a symbolic one); InputError when absent.
std::vector<int64_t> OnnxValueDims(const onnx::ModelProto& model, const std::string& name);

}  // namespace pairdepth
