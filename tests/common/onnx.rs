//! A tiny ONNX model written by hand (protobuf wire format), so the tests need no
//! model files and no Python: `sigmoid(conv1x1(input))`, a "salient object" score that is
//! high on red pixels.

fn varint(mut v: u64, out: &mut Vec<u8>) {
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(byte);
            return;
        }
        out.push(byte | 0x80);
    }
}

fn key(field: u32, wire: u8, out: &mut Vec<u8>) {
    varint(u64::from(field << 3 | u32::from(wire)), out);
}

fn int(field: u32, v: i64, out: &mut Vec<u8>) {
    key(field, 0, out);
    varint(v as u64, out);
}

fn bytes(field: u32, b: &[u8], out: &mut Vec<u8>) {
    key(field, 2, out);
    varint(b.len() as u64, out);
    out.extend_from_slice(b);
}

fn tensor(name: &str, dims: &[i64], values: &[f32]) -> Vec<u8> {
    let mut t = Vec::new();
    for &d in dims {
        int(1, d, &mut t);
    }
    int(2, 1, &mut t); // FLOAT
    bytes(8, name.as_bytes(), &mut t);
    let raw: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    bytes(9, &raw, &mut t);
    t
}

fn value_info(name: &str, dims: &[i64]) -> Vec<u8> {
    let mut shape = Vec::new();
    for &d in dims {
        let mut dim = Vec::new();
        int(1, d, &mut dim);
        bytes(1, &dim, &mut shape);
    }
    let mut tensor_type = Vec::new();
    int(1, 1, &mut tensor_type);
    bytes(2, &shape, &mut tensor_type);
    let mut ty = Vec::new();
    bytes(1, &tensor_type, &mut ty);
    let mut v = Vec::new();
    bytes(1, name.as_bytes(), &mut v);
    bytes(2, &ty, &mut v);
    v
}

fn node(op: &str, inputs: &[&str], output: &str, int_attrs: &[(&str, &[i64])]) -> Vec<u8> {
    let mut n = Vec::new();
    for i in inputs {
        bytes(1, i.as_bytes(), &mut n);
    }
    bytes(2, output.as_bytes(), &mut n);
    bytes(3, format!("{op}_0").as_bytes(), &mut n);
    bytes(4, op.as_bytes(), &mut n);
    for (name, values) in int_attrs {
        let mut a = Vec::new();
        bytes(1, name.as_bytes(), &mut a);
        for &v in *values {
            int(8, v, &mut a);
        }
        int(20, 7, &mut a); // AttributeType INTS
        bytes(5, &a, &mut n);
    }
    n
}

/// ONNX bytes of `sigmoid(w · rgb + b)` on a `[1, 3, size, size]` input; with inputs in
/// [0, 1] it scores red high and grey low.
pub fn red_saliency_model(size: i64) -> Vec<u8> {
    let mut graph = Vec::new();
    bytes(1, &node("Conv", &["input", "W", "B"], "logits", &[("kernel_shape", &[1, 1])]), &mut graph);
    bytes(1, &node("Sigmoid", &["logits"], "output", &[]), &mut graph);
    bytes(2, b"red", &mut graph);
    bytes(5, &tensor("W", &[1, 3, 1, 1], &[8.0, -4.0, -4.0]), &mut graph);
    bytes(5, &tensor("B", &[1], &[-2.0]), &mut graph);
    bytes(11, &value_info("input", &[1, 3, size, size]), &mut graph);
    bytes(12, &value_info("output", &[1, 1, size, size]), &mut graph);
    let mut opset = Vec::new();
    bytes(1, b"", &mut opset);
    int(2, 11, &mut opset);
    let mut model = Vec::new();
    int(1, 7, &mut model);
    bytes(2, b"descry-tests", &mut model);
    bytes(7, &graph, &mut model);
    bytes(8, &opset, &mut model);
    model
}
