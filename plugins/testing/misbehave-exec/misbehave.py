"""An exec plugin for descry's tests whose `describe` is right and whose `run` misbehaves
as its first argument says (the out-of-process companion of the native `misbehave`); further
arguments are ignored, but passed on to the process `grandchild` starts:

  exit        reads its input, writes to stderr, exits with status 3
  noread      exits at once without reading its input (descry's writes hit a closed pipe)
  garbage     answers a line that is not JSON
  short       announces samples it does not send
  error       answers {"error": ...}
  sleep       never answers
  sigterm     ignores SIGTERM and never answers
  huge        announces a 100000 x 100000 float32 output
  noline      writes 20 MB without a newline
  stderr      writes 20 MB to stderr, then exits with status 3
  grandchild  starts a process that keeps its stdout open, then exits without answering
  size        answers a 4 x 4 frame for a larger input frame
  index       answers a frame for a frame index no input holds
"""
import json
import signal
import subprocess
import sys
import time

mode = sys.argv[1]
req = json.loads(sys.stdin.readline())
if req["request"] == "describe":
    print(json.dumps({"protocol": 1, "operators": [{"name": "test.exec", "doc": "misbehaves",
        "inputs": [{"name": "frames", "type": "frames", "doc": "frames"}],
        "outputs": [{"name": "frames", "type": "frames", "doc": "frames"}]}]}))
    sys.exit(0)
if mode == "noread":
    sys.exit(0)
sys.stdin.buffer.read()
out = sys.stdout.buffer


def answer(items, data=b""):
    out.write((json.dumps({"outputs": [items]}) + "\n").encode())
    out.write(data)
    out.flush()


if mode == "exit":
    sys.stderr.write("exec test: giving up\n")
    sys.exit(3)
if mode == "garbage":
    print("hello, I am not JSON")
if mode == "sleep":
    time.sleep(600)
if mode == "sigterm":
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    time.sleep(600)
if mode == "short":
    answer([{"dtype": "uint8", "shape": [4, 4, 3], "index": 0}], b"abc")
if mode == "error":
    print(json.dumps({"error": "no frames I like"}))
if mode == "huge":
    answer([{"dtype": "float32", "shape": [100000, 100000, 2], "index": 0}])
    time.sleep(600)
if mode == "noline":
    for _ in range(20):
        out.write(b"x" * (1 << 20))
    out.flush()
    time.sleep(600)
if mode == "stderr":
    for _ in range(20):
        sys.stderr.write("noise " * ((1 << 20) // 6) + "\n")
    sys.stderr.write("exec test: the last line\n")
    sys.exit(3)
if mode == "grandchild":
    subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)", __file__] + sys.argv[2:])
    sys.exit(0)
if mode == "size":
    answer([{"dtype": "uint8", "shape": [4, 4, 3], "index": 0}], bytes(48))
if mode == "index":
    frame = req["inputs"][0][0]
    h, w, c = frame["shape"]
    answer([{"dtype": "uint8", "shape": [h, w, c], "index": 99}], bytes(h * w * c))
