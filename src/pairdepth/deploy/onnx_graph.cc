#include "pairdepth/deploy/onnx_graph.h"

#include <onnx/checker.h>
#include <onnx/shape_inference/implementation.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

namespace fs = std::filesystem;

OnnxGraphBuilder::OnnxGraphBuilder(std::string graph_name) { graph_.set_name(graph_name); }

std::string OnnxGraphBuilder::Unique(const std::string& hint) {
  const std::string base = hint.empty() ? "t" : hint;
  const int n = used_[base]++;
  return n == 0 ? base : base + "_" + std::to_string(n);
}

namespace {

void SetDims(onnx::ValueInfoProto* info, int elem_type, const std::vector<OnnxDim>& dims) {
  onnx::TypeProto_Tensor* t = info->mutable_type()->mutable_tensor_type();
  t->set_elem_type(elem_type);
  onnx::TensorShapeProto* shape = t->mutable_shape();
  for (const OnnxDim& d : dims) {
    onnx::TensorShapeProto_Dimension* dim = shape->add_dim();
    if (d.size >= 0) {
      dim->set_dim_value(d.size);
    } else {
      dim->set_dim_param(d.param);
    }
  }
}

}  // namespace

const std::string& OnnxGraphBuilder::Input(const std::string& name, int elem_type,
                                           const std::vector<OnnxDim>& dims,
                                           const std::string& doc) {
  THROW_CHECK_MSG(used_.count(name) == 0, "ONNX name " << name << " used twice");
  used_[name] = 1;
  onnx::ValueInfoProto* info = graph_.add_input();
  info->set_name(name);
  info->set_doc_string(doc);
  SetDims(info, elem_type, dims);
  return info->name();
}

void OnnxGraphBuilder::Output(const std::string& tensor, const std::string& name, int elem_type,
                              const std::vector<OnnxDim>& dims, const std::string& doc) {
  if (tensor != name) {
    THROW_CHECK_MSG(used_.count(name) == 0, "ONNX name " << name << " used twice");
    used_[name] = 1;
    bool renamed = false;
    for (onnx::NodeProto& node : *graph_.mutable_node()) {
      for (std::string& out : *node.mutable_output()) {
        if (out == tensor) {
          out = name;
          renamed = true;
        }
      }
      for (std::string& in : *node.mutable_input()) {
        if (in == tensor) in = name;
      }
    }
    THROW_CHECK_MSG(renamed, "graph output " << name << ": no node makes " << tensor);
  }
  onnx::ValueInfoProto* info = graph_.add_output();
  info->set_name(name);
  info->set_doc_string(doc);
  SetDims(info, elem_type, dims);
}

std::string OnnxGraphBuilder::Weight(const std::string& name, const std::vector<float>& values,
                                     const std::vector<int64_t>& dims, bool half) {
  int64_t count = 1;
  for (int64_t d : dims) count *= d;
  THROW_CHECK_EQ(count, static_cast<int64_t>(values.size()));
  onnx::TensorProto* t = graph_.add_initializer();
  t->set_name(Unique(name));
  for (int64_t d : dims) t->add_dims(d);
  if (half) {
    t->set_data_type(onnx::TensorProto_DataType_FLOAT16);
    std::string raw(values.size() * 2, '\0');
    for (size_t i = 0; i < values.size(); ++i) {
      const uint16_t bits = cv::float16_t(values[i]).bits();
      std::memcpy(&raw[2 * i], &bits, 2);  // little-endian, as ONNX's raw_data is
    }
    t->set_raw_data(raw);
  } else {
    t->set_data_type(onnx::TensorProto_DataType_FLOAT);
    t->set_raw_data(
        std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  }
  return t->name();
}

std::string OnnxGraphBuilder::Float(const std::vector<float>& values,
                                    const std::vector<int64_t>& dims) {
  // Never shared: OpenCV DNN 4.6 turns a Div by a constant into a multiplication by its
  // reciprocal computed in place on the constant's blob, so a divisor two Div nodes share
  // is inverted twice and the second node multiplies (found on the stack export, whose U
  // and L divide by the same normalisation).
  return Weight("const", values, dims, false);
}

std::string OnnxGraphBuilder::Int64(const std::vector<int64_t>& values) {
  std::ostringstream key;
  key << "i:";
  for (int64_t v : values) key << v << ",";
  auto it = constants_.find(key.str());
  if (it != constants_.end()) return it->second;
  onnx::TensorProto* t = graph_.add_initializer();
  t->set_name(Unique("shape"));
  t->set_data_type(onnx::TensorProto_DataType_INT64);
  t->add_dims(static_cast<int64_t>(values.size()));
  for (int64_t v : values) t->add_int64_data(v);
  constants_[key.str()] = t->name();
  return t->name();
}

std::vector<std::string> OnnxGraphBuilder::Nodes(const std::string& op,
                                                 const std::vector<std::string>& inputs,
                                                 int outputs,
                                                 const std::vector<OnnxAttr>& attributes,
                                                 const std::string& hint) {
  onnx::NodeProto* node = graph_.add_node();
  node->set_op_type(op);
  const std::string base = hint.empty() ? op : hint;
  node->set_name(Unique("n_" + base));
  for (const std::string& in : inputs) node->add_input(in);
  std::vector<std::string> names;
  for (int k = 0; k < outputs; ++k) {
    names.push_back(Unique(base));
    node->add_output(names.back());
  }
  for (const OnnxAttr& a : attributes) {
    onnx::AttributeProto* attr = node->add_attribute();
    attr->set_name(a.name);
    if (const auto* i = std::get_if<int64_t>(&a.value)) {
      attr->set_type(onnx::AttributeProto_AttributeType_INT);
      attr->set_i(*i);
    } else if (const auto* f = std::get_if<float>(&a.value)) {
      attr->set_type(onnx::AttributeProto_AttributeType_FLOAT);
      attr->set_f(*f);
    } else if (const auto* s = std::get_if<std::string>(&a.value)) {
      attr->set_type(onnx::AttributeProto_AttributeType_STRING);
      attr->set_s(*s);
    } else {
      attr->set_type(onnx::AttributeProto_AttributeType_INTS);
      for (int64_t v : std::get<std::vector<int64_t>>(a.value)) attr->add_ints(v);
    }
  }
  return names;
}

std::string OnnxGraphBuilder::Node(const std::string& op, const std::vector<std::string>& inputs,
                                   const std::vector<OnnxAttr>& attributes,
                                   const std::string& hint) {
  return Nodes(op, inputs, 1, attributes, hint).front();
}

onnx::ModelProto OnnxGraphBuilder::Finish(int opset, const std::string& producer_version,
                                          const std::map<std::string, std::string>& metadata,
                                          const std::string& doc) {
  if (opset < 13 || opset > 17) {
    THROW_INPUT_ERROR << "--opset " << opset
                      << ": pairdepth exports opsets 13 to 17 (its graph uses opset-13 Split, "
                         "Slice, Pad and Resize; libonnx 1.12 knows opsets up to 17)";
  }
  onnx::ModelProto model;
  model.set_ir_version(8);
  model.set_producer_name("pairdepth");
  model.set_producer_version(producer_version);
  model.set_doc_string(doc);
  onnx::OperatorSetIdProto* id = model.add_opset_import();
  id->set_domain("");
  id->set_version(opset);
  for (const auto& [key, value] : metadata) {
    onnx::StringStringEntryProto* entry = model.add_metadata_props();
    entry->set_key(key);
    entry->set_value(value);
  }
  *model.mutable_graph() = graph_;
  return model;
}

void CheckOnnxModel(const onnx::ModelProto& model, const std::string& what) {
  try {
    onnx::checker::check_model(model);
    onnx::ModelProto copy = model;
    onnx::shape_inference::InferShapes(copy, onnx::OpSchemaRegistry::Instance(),
                                       onnx::ShapeInferenceOptions(true, 1, false));
  } catch (const std::exception& e) {
    THROW_INPUT_ERROR << what << ": the ONNX checker refuses the model: " << e.what();
  }
}

// --- Shape folding -----------------------------------------------------------------------

namespace {

// A small constant tensor during folding: values as doubles (exact for the integers of
// shape arithmetic), its ONNX element type and dims.
struct SmallTensor {
  int type = onnx::TensorProto_DataType_INT64;
  std::vector<int64_t> dims;
  std::vector<double> values;
};

bool ReadSmallTensor(const onnx::TensorProto& t, SmallTensor* out) {
  const int type = t.data_type();
  if (type != onnx::TensorProto_DataType_INT64 && type != onnx::TensorProto_DataType_FLOAT &&
      type != onnx::TensorProto_DataType_INT32) {
    return false;
  }
  int64_t count = 1;
  for (int64_t d : t.dims()) count *= d;
  if (count > 64) return false;  // weights, not shape arithmetic
  out->type = type == onnx::TensorProto_DataType_INT32 ? onnx::TensorProto_DataType_INT64 : type;
  out->dims.assign(t.dims().begin(), t.dims().end());
  out->values.clear();
  const std::string& raw = t.raw_data();
  for (int64_t i = 0; i < count; ++i) {
    double v = 0;
    if (type == onnx::TensorProto_DataType_INT64) {
      int64_t x = 0;
      if (!raw.empty()) {
        std::memcpy(&x, raw.data() + 8 * i, 8);
      } else {
        x = t.int64_data(static_cast<int>(i));
      }
      v = static_cast<double>(x);
    } else if (type == onnx::TensorProto_DataType_INT32) {
      int32_t x = 0;
      if (!raw.empty()) {
        std::memcpy(&x, raw.data() + 4 * i, 4);
      } else {
        x = t.int32_data(static_cast<int>(i));
      }
      v = x;
    } else {
      float x = 0;
      if (!raw.empty()) {
        std::memcpy(&x, raw.data() + 4 * i, 4);
      } else {
        x = t.float_data(static_cast<int>(i));
      }
      v = x;
    }
    out->values.push_back(v);
  }
  return true;
}

onnx::TensorProto WriteSmallTensor(const std::string& name, const SmallTensor& t) {
  onnx::TensorProto out;
  out.set_name(name);
  out.set_data_type(t.type);
  for (int64_t d : t.dims) out.add_dims(d);
  for (double v : t.values) {
    if (t.type == onnx::TensorProto_DataType_INT64) {
      out.add_int64_data(static_cast<int64_t>(v));
    } else {
      out.add_float_data(static_cast<float>(v));
    }
  }
  return out;
}

int64_t Attr(const onnx::NodeProto& node, const std::string& name, int64_t fallback) {
  for (const onnx::AttributeProto& a : node.attribute()) {
    if (a.name() == name) return a.i();
  }
  return fallback;
}

double Round(int type, double v) {
  return type == onnx::TensorProto_DataType_FLOAT ? static_cast<double>(static_cast<float>(v)) : v;
}

// Evaluates `node` when it is a foldable op over known tensors; false otherwise.
bool Evaluate(const onnx::NodeProto& node, const std::vector<const SmallTensor*>& in,
              SmallTensor* out) {
  const std::string& op = node.op_type();
  const auto all = [&]() {
    return std::all_of(in.begin(), in.end(), [](const SmallTensor* t) { return t != nullptr; });
  };
  if (in.empty() || !all()) return false;
  if (op == "Add" || op == "Sub" || op == "Mul" || op == "Div") {
    const SmallTensor& a = *in[0];
    const SmallTensor& b = *in[1];
    if (a.type != b.type) return false;
    const size_t n = std::max(a.values.size(), b.values.size());
    if (!(a.values.size() == n || a.values.size() == 1) ||
        !(b.values.size() == n || b.values.size() == 1)) {
      return false;
    }
    *out = a.values.size() == n ? a : b;
    for (size_t i = 0; i < n; ++i) {
      const double x = a.values[a.values.size() == 1 ? 0 : i];
      const double y = b.values[b.values.size() == 1 ? 0 : i];
      double r = op == "Add" ? x + y : op == "Sub" ? x - y : op == "Mul" ? x * y : x / y;
      if (op == "Div" && a.type == onnx::TensorProto_DataType_INT64) r = std::trunc(r);
      out->values[i] = Round(a.type, r);
    }
    return true;
  }
  if (op == "Ceil" || op == "Floor") {
    *out = *in[0];
    for (double& v : out->values) v = op == "Ceil" ? std::ceil(v) : std::floor(v);
    return true;
  }
  if (op == "Cast") {
    const int64_t to = Attr(node, "to", 0);
    if (to != onnx::TensorProto_DataType_INT64 && to != onnx::TensorProto_DataType_FLOAT) {
      return false;
    }
    *out = *in[0];
    out->type = static_cast<int>(to);
    for (double& v : out->values)
      v = to == onnx::TensorProto_DataType_INT64 ? std::trunc(v) : Round(to, v);
    return true;
  }
  if (op == "Concat") {
    out->type = in[0]->type;
    out->values.clear();
    for (const SmallTensor* t : in) {
      if (t->dims.size() != 1 || t->type != out->type) return false;
      out->values.insert(out->values.end(), t->values.begin(), t->values.end());
    }
    out->dims = {static_cast<int64_t>(out->values.size())};
    return true;
  }
  if (op == "Slice") {
    const SmallTensor& data = *in[0];
    if (data.dims.size() != 1 || in.size() < 3) return false;
    const int64_t n = data.dims[0];
    auto clampi = [&](double v) {
      int64_t i = static_cast<int64_t>(v);
      if (i < 0) i += n;
      return std::clamp<int64_t>(i, 0, n);
    };
    const int64_t start = clampi(in[1]->values.at(0));
    const int64_t end = clampi(std::min<double>(in[2]->values.at(0), static_cast<double>(n)));
    if (in.size() > 4 && in[4]->values.at(0) != 1) return false;
    *out = data;
    out->values.assign(data.values.begin() + start, data.values.begin() + std::max(start, end));
    out->dims = {static_cast<int64_t>(out->values.size())};
    return true;
  }
  if (op == "Gather") {
    const SmallTensor& data = *in[0];
    if (data.dims.size() != 1 || Attr(node, "axis", 0) != 0) return false;
    *out = *in[1];
    out->type = data.type;
    for (double& v : out->values) {
      int64_t i = static_cast<int64_t>(v);
      if (i < 0) i += data.dims[0];
      v = data.values.at(static_cast<size_t>(i));
    }
    return true;
  }
  if (op == "Range") {
    const double start = in[0]->values.at(0), limit = in[1]->values.at(0),
                 delta = in[2]->values.at(0);
    if (delta == 0) return false;
    const double count = std::max(0.0, std::ceil((limit - start) / delta));
    if (count > 1 << 16) return false;  // not shape arithmetic
    out->type = in[0]->type;
    out->values.clear();
    for (int64_t i = 0; i < static_cast<int64_t>(count); ++i) {
      out->values.push_back(Round(out->type, start + static_cast<double>(i) * delta));
    }
    out->dims = {static_cast<int64_t>(out->values.size())};
    return true;
  }
  if (op == "Squeeze" && in.size() == 1) {  // all size-1 dims
    *out = *in[0];
    out->dims.erase(std::remove(out->dims.begin(), out->dims.end(), 1), out->dims.end());
    return true;
  }
  if (op == "Reshape" || op == "Unsqueeze") {
    *out = *in[0];
    if (op == "Reshape") {
      out->dims.clear();
      for (double v : in[1]->values) out->dims.push_back(static_cast<int64_t>(v));
      int64_t known = 1, unknown = -1;
      for (size_t i = 0; i < out->dims.size(); ++i) {
        if (out->dims[i] == -1) {
          unknown = static_cast<int64_t>(i);
        } else {
          known *= out->dims[i];
        }
      }
      if (unknown >= 0) out->dims[unknown] = static_cast<int64_t>(in[0]->values.size()) / known;
    } else {
      std::vector<int64_t> axes;
      for (double v : in[1]->values) axes.push_back(static_cast<int64_t>(v));
      std::sort(axes.begin(), axes.end());
      for (int64_t a : axes) out->dims.insert(out->dims.begin() + a, 1);
    }
    return true;
  }
  return false;
}

}  // namespace

onnx::ModelProto SpecializeInputShapes(const onnx::ModelProto& model,
                                       const std::map<std::string, std::vector<int64_t>>& shapes) {
  onnx::ModelProto out = model;
  onnx::GraphProto* g = out.mutable_graph();
  std::map<std::string, std::vector<int64_t>> input_dims;
  for (onnx::ValueInfoProto& input : *g->mutable_input()) {
    onnx::TensorShapeProto* shape = input.mutable_type()->mutable_tensor_type()->mutable_shape();
    const auto it = shapes.find(input.name());
    if (it != shapes.end()) {
      if (static_cast<size_t>(shape->dim_size()) != it->second.size()) {
        THROW_INPUT_ERROR << "input " << input.name() << ": " << it->second.size()
                          << " sizes given for a tensor of rank " << shape->dim_size();
      }
      for (int k = 0; k < shape->dim_size(); ++k) {
        onnx::TensorShapeProto_Dimension* dim = shape->mutable_dim(k);
        if (dim->has_dim_value() && dim->dim_value() != it->second[k]) {
          THROW_INPUT_ERROR << "input " << input.name() << ": dimension " << k << " is fixed at "
                            << dim->dim_value() << " in the model, not " << it->second[k];
        }
        dim->clear_dim_param();
        dim->set_dim_value(it->second[k]);
      }
    }
    std::vector<int64_t> dims;
    bool known = true;
    for (const auto& dim : shape->dim()) {
      known = known && dim.has_dim_value();
      dims.push_back(dim.has_dim_value() ? dim.dim_value() : -1);
    }
    if (known) input_dims[input.name()] = dims;
  }

  std::map<std::string, SmallTensor> constants;
  for (const onnx::TensorProto& t : g->initializer()) {
    SmallTensor small;
    if (ReadSmallTensor(t, &small)) constants[t.name()] = small;
  }
  std::set<std::string> graph_outputs;
  for (const auto& o : g->output()) graph_outputs.insert(o.name());
  google::protobuf::RepeatedPtrField<onnx::NodeProto> kept;
  for (const onnx::NodeProto& node : g->node()) {
    SmallTensor result;
    bool folded = false;
    if (node.output_size() == 1 && graph_outputs.count(node.output(0)) == 0) {
      if (node.op_type() == "Shape" && node.input_size() == 1 &&
          input_dims.count(node.input(0)) > 0 && node.attribute_size() == 0) {
        const std::vector<int64_t>& d = input_dims[node.input(0)];
        result.type = onnx::TensorProto_DataType_INT64;
        result.dims = {static_cast<int64_t>(d.size())};
        result.values.assign(d.begin(), d.end());
        folded = true;
      } else {
        std::vector<const SmallTensor*> in;
        for (const std::string& name : node.input()) {
          const auto it = constants.find(name);
          in.push_back(name.empty() || it == constants.end() ? nullptr : &it->second);
        }
        folded = Evaluate(node, in, &result);
      }
    }
    if (folded) {
      constants[node.output(0)] = result;
      *g->add_initializer() = WriteSmallTensor(node.output(0), result);
    } else {
      *kept.Add() = node;
    }
  }
  *g->mutable_node() = kept;
  // Initializers no node reads any more.
  std::set<std::string> read;
  for (const onnx::NodeProto& node : g->node())
    read.insert(node.input().begin(), node.input().end());
  google::protobuf::RepeatedPtrField<onnx::TensorProto> used;
  for (const onnx::TensorProto& t : g->initializer()) {
    if (read.count(t.name()) > 0 || graph_outputs.count(t.name()) > 0) *used.Add() = t;
  }
  *g->mutable_initializer() = used;
  return out;
}

bool HasFloat16(const onnx::ModelProto& model) {
  for (const onnx::TensorProto& t : model.graph().initializer()) {
    if (t.data_type() == onnx::TensorProto_DataType_FLOAT16) return true;
  }
  return false;
}

onnx::ModelProto WidenFloat16(const onnx::ModelProto& model) {
  onnx::ModelProto out = model;
  onnx::GraphProto* g = out.mutable_graph();
  for (onnx::TensorProto& t : *g->mutable_initializer()) {
    if (t.data_type() != onnx::TensorProto_DataType_FLOAT16) continue;
    std::vector<float> values;
    const std::string& raw = t.raw_data();
    if (!raw.empty()) {
      for (size_t i = 0; i + 1 < raw.size(); i += 2) {
        uint16_t bits = 0;
        std::memcpy(&bits, raw.data() + i, 2);
        values.push_back(static_cast<float>(cv::float16_t::fromBits(bits)));
      }
    } else {
      for (int32_t bits : t.int32_data()) {
        values.push_back(static_cast<float>(cv::float16_t::fromBits(static_cast<uint16_t>(bits))));
      }
    }
    t.clear_int32_data();
    t.set_data_type(onnx::TensorProto_DataType_FLOAT);
    t.set_raw_data(
        std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)));
  }
  for (onnx::NodeProto& node : *g->mutable_node()) {
    if (node.op_type() != "Cast") continue;
    for (onnx::AttributeProto& a : *node.mutable_attribute()) {
      if (a.name() == "to" && a.i() == onnx::TensorProto_DataType_FLOAT16) {
        a.set_i(onnx::TensorProto_DataType_FLOAT);
      }
    }
  }
  return out;
}

onnx::ModelProto ReadOnnxModel(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) THROW_INPUT_ERROR << file.string() << ": file not found";
  std::ifstream in(file, std::ios::binary);
  onnx::ModelProto model;
  if (!in || !model.ParseFromIstream(&in)) {
    THROW_INPUT_ERROR << file.string() << ": not an ONNX model (protobuf parse failed; truncated?)";
  }
  if (!model.has_graph() || model.graph().node_size() == 0) {
    THROW_INPUT_ERROR << file.string() << ": an ONNX file without a graph";
  }
  return model;
}

void WriteOnnxModel(const onnx::ModelProto& model, const fs::path& file, bool overwrite) {
  std::string bytes;
  THROW_CHECK_MSG(model.SerializeToString(&bytes), "cannot serialise the ONNX model");
  WriteFileAtomic(file, bytes, overwrite);
}

std::map<std::string, std::string> OnnxMetadata(const onnx::ModelProto& model) {
  std::map<std::string, std::string> out;
  for (const auto& entry : model.metadata_props()) out[entry.key()] = entry.value();
  return out;
}

std::vector<int64_t> OnnxValueDims(const onnx::ModelProto& model, const std::string& name) {
  for (const auto* list : {&model.graph().input(), &model.graph().output()}) {
    for (const onnx::ValueInfoProto& v : *list) {
      if (v.name() != name) continue;
      std::vector<int64_t> dims;
      for (const auto& d : v.type().tensor_type().shape().dim()) {
        dims.push_back(d.has_dim_value() ? d.dim_value() : -1);
      }
      return dims;
    }
  }
  THROW_INPUT_ERROR << "the ONNX model has no input or output named " << name;
}

}  // namespace pairdepth
