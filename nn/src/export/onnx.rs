//! An ONNX graph under construction: float initializers, the handful of operators descry's
//! networks need (opset 13), each output's shape worked out as it is added, and the model
//! file around it. Field numbers are those of `onnx.proto` (IR version 7).

use super::proto::Msg;

/// The opset the graph's operators are written for.
pub const OPSET: i64 = 13;

/// ONNX IR version matching [`OPSET`] (ONNX 1.8).
const IR_VERSION: i64 = 7;

/// `TensorProto.DataType` codes.
const FLOAT: i64 = 1;
const INT64: i64 = 7;

/// A value in the graph: its name and its `[C, H, W]` (the batch is the input's).
#[derive(Clone, Debug)]
pub struct Value {
    /// Name in the graph.
    pub name: String,
    /// Channels.
    pub c: usize,
    /// Height.
    pub h: usize,
    /// Width.
    pub w: usize,
}

/// A weight: its dims and row-major values.
#[derive(Clone, Debug)]
pub struct Weight {
    /// Dims.
    pub dims: Vec<usize>,
    /// Values.
    pub values: Vec<f32>,
}

/// A convolution's geometry.
#[derive(Clone, Copy, Debug)]
pub struct Geometry {
    /// Kernel size (square).
    pub k: usize,
    /// Stride.
    pub stride: usize,
    /// Padding on every side.
    pub pad: usize,
    /// Groups (1: dense; the channel count: depthwise).
    pub groups: usize,
}

/// Attribute values (`AttributeProto`: field 3 int, 4 string, 8 ints; type 2, 3, 7).
enum Attr {
    Int(i64),
    Str(&'static str),
    Ints(Vec<i64>),
}

/// The graph being built.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<Msg>,
    initializers: Vec<Msg>,
    count: usize,
}

fn attribute(name: &str, value: &Attr) -> Msg {
    let m = Msg::new().str(1, name);
    match value {
        Attr::Int(i) => m.int(3, *i).int(20, 2),
        Attr::Str(s) => m.bytes(4, s.as_bytes()).int(20, 3),
        Attr::Ints(v) => m.ints(8, v).int(20, 7),
    }
}

fn value_info(name: &str, dims: &[Result<usize, &str>]) -> Msg {
    let shape = dims.iter().fold(Msg::new(), |s, d| {
        s.msg(
            1,
            &match d {
                Ok(v) => Msg::new().int(1, *v as i64),
                Err(p) => Msg::new().str(2, p),
            },
        )
    });
    let tensor = Msg::new().int(1, FLOAT).msg(2, &shape);
    Msg::new().str(1, name).msg(2, &Msg::new().msg(1, &tensor))
}

impl Graph {
    /// A fresh name with `prefix`.
    fn fresh(&mut self, prefix: &str) -> String {
        self.count += 1;
        format!("{prefix}_{}", self.count)
    }

    /// Adds a float initializer; returns its name.
    pub fn weight(&mut self, prefix: &str, w: &Weight) -> String {
        let name = self.fresh(prefix);
        let raw: Vec<u8> = w.values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let dims: Vec<i64> = w.dims.iter().map(|&d| d as i64).collect();
        self.initializers.push(Msg::new().ints(1, &dims).int(2, FLOAT).str(8, &name).bytes(9, &raw));
        name
    }

    /// Adds an int64 vector initializer; returns its name.
    fn int64s(&mut self, prefix: &str, values: &[i64]) -> String {
        let name = self.fresh(prefix);
        let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.initializers.push(Msg::new().int(1, values.len() as i64).int(2, INT64).str(8, &name).bytes(9, &raw));
        name
    }

    /// Adds a float scalar initializer (dims `[]`); returns its name.
    fn scalar(&mut self, prefix: &str, v: f32) -> String {
        let name = self.fresh(prefix);
        self.initializers.push(Msg::new().int(2, FLOAT).str(8, &name).bytes(9, &v.to_le_bytes()));
        name
    }

    /// Adds node `op` reading `inputs`; returns its output's name.
    fn node(&mut self, op: &str, inputs: &[&str], attrs: &[(&str, Attr)]) -> String {
        let out = self.fresh(&op.to_lowercase());
        let mut m = Msg::new();
        for i in inputs {
            m = m.str(1, i);
        }
        m = m.str(2, &out).str(3, &out).str(4, op);
        for (name, value) in attrs {
            m = m.msg(5, &attribute(name, value));
        }
        self.nodes.push(m);
        out
    }

    /// A convolution of `x` by `weight` (`[out, in / groups, k, k]`) with `bias`.
    pub fn conv(&mut self, x: &Value, weight: &Weight, bias: &Weight, g: Geometry) -> Value {
        let (w, b) = (self.weight("w", weight), self.weight("b", bias));
        let (k, s, p) = (g.k as i64, g.stride as i64, g.pad as i64);
        let attrs = [
            ("kernel_shape", Attr::Ints(vec![k, k])),
            ("strides", Attr::Ints(vec![s, s])),
            ("pads", Attr::Ints(vec![p, p, p, p])),
            ("dilations", Attr::Ints(vec![1, 1])),
            ("group", Attr::Int(g.groups as i64)),
        ];
        let name = self.node("Conv", &[&x.name, &w, &b], &attrs);
        let size = |n: usize| (n + 2 * g.pad - g.k) / g.stride + 1;
        Value { name, c: weight.dims[0], h: size(x.h), w: size(x.w) }
    }

    /// A transposed convolution of `x` by `weight` (`[in, out, k, k]`) with `bias`, padding
    /// `g.pad` and extra output rows and columns `out_pad`.
    pub fn conv_transpose(&mut self, x: &Value, weight: &Weight, bias: &Weight, g: Geometry, out_pad: usize) -> Value {
        let (w, b) = (self.weight("w", weight), self.weight("b", bias));
        let (k, s, p, o) = (g.k as i64, g.stride as i64, g.pad as i64, out_pad as i64);
        let attrs = [
            ("kernel_shape", Attr::Ints(vec![k, k])),
            ("strides", Attr::Ints(vec![s, s])),
            ("pads", Attr::Ints(vec![p, p, p, p])),
            ("output_padding", Attr::Ints(vec![o, o])),
            ("dilations", Attr::Ints(vec![1, 1])),
            ("group", Attr::Int(1)),
        ];
        let name = self.node("ConvTranspose", &[&x.name, &w, &b], &attrs);
        let size = |n: usize| (n - 1) * g.stride + g.k + out_pad - 2 * g.pad;
        Value { name, c: weight.dims[1], h: size(x.h), w: size(x.w) }
    }

    /// `max(x, 0)`.
    pub fn relu(&mut self, x: &Value) -> Value {
        Value { name: self.node("Relu", &[&x.name], &[]), ..x.clone() }
    }

    /// `x` clipped to [0, 6], as `relu(x) − relu(x − 6)` (OpenCV 4.6 reads only the
    /// attribute form of `Clip` that opset 13 no longer has).
    pub fn relu6(&mut self, x: &Value) -> Value {
        let six = self.scalar("minus_six", -6.0);
        let shifted = Value { name: self.node("Add", &[&x.name, &six], &[]), ..x.clone() };
        let (low, high) = (self.relu(x), self.relu(&shifted));
        Value { name: self.node("Sub", &[&low.name, &high.name], &[]), ..x.clone() }
    }

    /// `a + b` (same shapes).
    pub fn add(&mut self, a: &Value, b: &Value) -> Value {
        Value { name: self.node("Add", &[&a.name, &b.name], &[]), ..a.clone() }
    }

    /// 3×3 max-pooling with stride 2 and padding 1.
    pub fn max_pool(&mut self, x: &Value) -> Value {
        let attrs = [
            ("kernel_shape", Attr::Ints(vec![3, 3])),
            ("strides", Attr::Ints(vec![2, 2])),
            ("pads", Attr::Ints(vec![1, 1, 1, 1])),
        ];
        let size = |n: usize| (n + 2 - 3) / 2 + 1;
        Value { name: self.node("MaxPool", &[&x.name], &attrs), h: size(x.h), w: size(x.w), ..x.clone() }
    }

    /// `x` extended by `bottom` rows and `right` columns, copies of its last row and column.
    pub fn pad_edge(&mut self, x: &Value, bottom: usize, right: usize) -> Value {
        let pads = self.int64s("pads", &[0, 0, 0, 0, 0, 0, bottom as i64, right as i64]);
        let name = self.node("Pad", &[&x.name, &pads], &[("mode", Attr::Str("edge"))]);
        Value { name, h: x.h + bottom, w: x.w + right, ..x.clone() }
    }

    /// The top-left `h`×`w` of `x` (`x` itself when it is that size).
    pub fn crop(&mut self, x: &Value, h: usize, w: usize) -> Value {
        if (x.h, x.w) == (h, w) {
            return x.clone();
        }
        let starts = self.int64s("starts", &[0, 0]);
        let ends = self.int64s("ends", &[h as i64, w as i64]);
        let axes = self.int64s("axes", &[2, 3]);
        Value { name: self.node("Slice", &[&x.name, &starts, &ends, &axes], &[]), h, w, ..x.clone() }
    }

    /// Nearest-neighbour ×2 up-sampling (each value copied into a 2×2 block).
    pub fn upsample2(&mut self, x: &Value) -> Value {
        let scales = self.weight("scales", &Weight { dims: vec![4], values: vec![1.0, 1.0, 2.0, 2.0] });
        let attrs = [
            ("mode", Attr::Str("nearest")),
            ("coordinate_transformation_mode", Attr::Str("asymmetric")),
            ("nearest_mode", Attr::Str("floor")),
        ];
        let name = self.node("Resize", &[&x.name, "", &scales], &attrs);
        Value { name, h: 2 * x.h, w: 2 * x.w, ..x.clone() }
    }

    /// Each pixel's channel vector divided by its Euclidean length. Written with operators
    /// every ONNX runtime has (OpenCV 4.6 has no `LpNormalization`, nor broadcasting
    /// division): the squares summed over channels by a 1×1 convolution of ones, the square
    /// root spread back over the channels by another, then an element-wise division.
    pub fn l2_normalize(&mut self, x: &Value) -> Value {
        let ones = |dims: Vec<usize>| Weight { values: vec![1.0; dims.iter().product()], dims };
        let zeros = |n: usize| Weight { dims: vec![n], values: vec![0.0; n] };
        let one = Geometry { k: 1, stride: 1, pad: 0, groups: 1 };
        let squares = Value { name: self.node("Mul", &[&x.name, &x.name], &[]), ..x.clone() };
        let sum = self.conv(&squares, &ones(vec![1, x.c, 1, 1]), &zeros(1), one);
        let norm = Value { name: self.node("Sqrt", &[&sum.name], &[]), ..sum };
        let spread = self.conv(&norm, &ones(vec![x.c, 1, 1, 1]), &zeros(x.c), one);
        Value { name: self.node("Div", &[&x.name, &spread.name], &[]), ..x.clone() }
    }

    /// The model file: this graph with `input` (`[N, 3, H, W]`) and `output`, and the
    /// key–value `metadata`.
    pub fn model(self, input: &Value, output: &Value, metadata: &[(&str, String)]) -> Vec<u8> {
        let dims = |v: &Value| [Err("N"), Ok(v.c), Ok(v.h), Ok(v.w)];
        let mut graph = Msg::new();
        for n in &self.nodes {
            graph = graph.msg(1, n);
        }
        graph = graph.str(2, "descry");
        for t in &self.initializers {
            graph = graph.msg(5, t);
        }
        graph = graph.msg(11, &value_info(&input.name, &dims(input))).msg(12, &value_info(&output.name, &dims(output)));
        let mut model = Msg::new()
            .int(1, IR_VERSION)
            .str(2, "descry")
            .str(3, env!("CARGO_PKG_VERSION"))
            .msg(7, &graph)
            .msg(8, &Msg::new().str(1, "").int(2, OPSET));
        for (k, v) in metadata {
            model = model.msg(14, &Msg::new().str(1, k).str(2, v));
        }
        model.into_bytes()
    }

    /// The graph input `name`, of `c`×`h`×`w` per batch item (declared by [`Graph::model`]).
    pub fn input(name: &str, c: usize, h: usize, w: usize) -> Value {
        Value { name: name.into(), c, h, w }
    }

    /// Marks `x` as the output named `name` (an `Identity` node).
    pub fn output(&mut self, x: &Value, name: &str) -> Value {
        self.nodes.push(Msg::new().str(1, &x.name).str(2, name).str(3, name).str(4, "Identity"));
        Value { name: name.into(), ..x.clone() }
    }
}
