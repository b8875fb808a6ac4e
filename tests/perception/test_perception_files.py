"""Camera models, depth corrections and point clouds from and to files."""

from __future__ import annotations

import numpy as np
import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.perception.camera_model import (KINECT2_IR, CameraModel, load_camera_model,
                                             save_camera_model)
from aroa_bt.perception.depth_correction import DepthCorrection, load_depth_correction
from aroa_bt.perception.pointcloud import (PointField, decode_pointcloud2, encode_pointcloud2,
                                           lzf_decompress, read_pcd)

CAM = CameraModel(512, 424, 364.9673, 365.5174, 257.1881, 210.7663,
                  (0.1313, -0.5654, -0.000805, 0.000898, 0.7451))


@pytest.mark.parametrize("fmt", ["aroa", "iai"])
def test_camera_model_round_trip(tmp_path, fmt):
    path = tmp_path / f"cam_{fmt}.yaml"
    save_camera_model(CAM, path, format=fmt)
    back = load_camera_model(path)
    assert back == CAM


def test_iai_form_has_the_header_kinect2_bridge_reads(tmp_path):
    path = tmp_path / "calib_ir.yaml"
    save_camera_model(KINECT2_IR, path, format="iai")
    text = path.read_text()
    assert text.startswith("%YAML:1.0")
    assert "cameraMatrix" in text and "distortionCoefficients" in text
    assert load_camera_model(path).dist == (0.0,) * 5


def test_iai_file_without_a_size_is_a_kinect2_ir_image(tmp_path):
    path = tmp_path / "calib_ir.yaml"
    path.write_text("%YAML:1.0\n---\ncameraMatrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                    "   data: [ 365., 0., 256., 0., 365., 212., 0., 0., 1. ]\n")
    cam = load_camera_model(path)
    assert (cam.width, cam.height, cam.fx, cam.cx, cam.dist) == (512, 424, 365.0, 256.0, ())


def test_libfreenect2_pixel_centre_is_converted(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text("model: pinhole\npixel_centre: libfreenect2\nwidth: 512\nheight: 424\n"
                    "fx: 365.0\nfy: 365.0\ncx: 256.0\ncy: 212.0\n")
    cam = load_camera_model(path)
    assert (cam.cx, cam.cy) == (255.5, 211.5)


@pytest.mark.parametrize("text,key", [
    ("model: pinhole\nwidth: 512\nheight: 424\nfx: 365\nfy: 365\ncx: 256\n", "cy"),
    ("model: pinhole\nwidth: 512\nheight: 424\nfx: -1\nfy: 365\ncx: 256\ncy: 212\n", "fx"),
    ("model: pinhole\nwidth: 512.5\nheight: 424\nfx: 1\nfy: 365\ncx: 256\ncy: 212\n", "width"),
    ("model: fisheye\nwidth: 512\nheight: 424\nfx: 1\nfy: 365\ncx: 256\ncy: 212\n", "model"),
    ("model: pinhole\nwidth: 512\nheight: 424\nfx: 1\nfy: 365\ncx: 256\ncy: 212\ndist: [1, 2]\n", "dist"),
    ("model: pinhole\nwidth: 512\nheight: 424\nfx: 1\nfy: 365\ncx: 256\ncy: 212\nfocal: 3\n", "focal"),
    ("%YAML:1.0\n---\ndistortionCoefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
     "   data: [ 0., 0., 0., 0., 0. ]\n", "cameraMatrix"),
])
def test_bad_camera_file_names_file_and_key(tmp_path, text, key):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        load_camera_model(path)
    assert e.value.file == str(path) and e.value.key == key
    assert str(path) in str(e.value)


def test_missing_camera_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_camera_model(tmp_path / "nope.yaml")


def test_depth_correction_round_trip_and_model(tmp_path):
    corr = DepthCorrection(shift_m=-0.02375, a=0.004, b=-0.024, c=0.03)
    path = tmp_path / "depth.yaml"
    corr.save(path)
    assert DepthCorrection.load(path) == corr
    m = corr.map_for_size(5, 3)
    # Centre pixel: shift + a; right edge + b, bottom edge + c.
    assert m[1, 2] == pytest.approx(-0.02375 + 0.004)
    assert m[1, 4] - m[1, 2] == pytest.approx(-0.024)
    assert m[2, 2] - m[1, 2] == pytest.approx(0.03)
    assert m[0, 0] - m[1, 2] == pytest.approx(0.024 - 0.03)


def test_depth_correction_apply_keeps_invalid_invalid():
    d = np.array([[1.0, np.nan], [0.0, 2.0]], np.float32)
    out = DepthCorrection(shift_m=0.1).apply(d)
    assert out[0, 0] == pytest.approx(1.1) and out[1, 1] == pytest.approx(2.1)
    assert np.isnan(out[0, 1]) and np.isnan(out[1, 0])


@pytest.mark.parametrize("text,key", [("model: linear_depth_bias\nshift_m: abc\n", "shift_m"),
                                      ("model: quadratic\n", "model"),
                                      ("shift_m: 0\nd: 1\n", "d")])
def test_bad_depth_correction_file(tmp_path, text, key):
    path = tmp_path / "d.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        load_depth_correction(path)
    assert e.value.key == key and e.value.file == str(path)


# ------------------------------------------------------------------------- point clouds
def _cloud(h=4, w=5, seed=0):
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(h, w, 3)).astype(np.float32)
    xyz[1, 2] = np.nan
    return xyz


@pytest.mark.parametrize("point_step,big,pad", [(12, False, 0), (16, False, 0), (32, True, 7), (20, False, 3)])
def test_pointcloud2_round_trip(point_step, big, pad):
    xyz = _cloud()
    msg = encode_pointcloud2(xyz, point_step=point_step, is_bigendian=big, row_pad=pad)
    out = decode_pointcloud2(**msg)
    np.testing.assert_array_equal(out, xyz)


def test_pointcloud2_fields_in_any_order_with_extra_fields():
    """A kinect2_bridge-style layout: x y z padding rgb, but listed out of order, as dicts."""
    xyz = _cloud(3, 4)
    h, w = xyz.shape[:2]
    rec = np.zeros((h, w), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("pad", "<f4"), ("rgb", "<u4")])
    rec["x"], rec["y"], rec["z"] = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    rec["rgb"] = 0xFF00FF
    fields = [{"name": "rgb", "offset": 16, "datatype": 7, "count": 1},
              {"name": "z", "offset": 8, "datatype": 7, "count": 1},
              {"name": "x", "offset": 0, "datatype": 7, "count": 1},
              {"name": "y", "offset": 4, "datatype": 7, "count": 1}]
    out = decode_pointcloud2(fields, 20, 20 * w, False, h, w, rec.tobytes())
    np.testing.assert_array_equal(out, xyz)


def test_pointcloud2_message_object_and_errors():
    from types import SimpleNamespace

    from aroa_bt.perception.pointcloud import decode_message

    xyz = _cloud()
    msg = SimpleNamespace(**encode_pointcloud2(xyz))
    np.testing.assert_array_equal(decode_message(msg), xyz)
    with pytest.raises(ValueError, match="bytes"):
        decode_pointcloud2(msg.fields, msg.point_step, msg.row_step, False, msg.height, msg.width, msg.data[:-1])
    with pytest.raises(ValueError, match="no field z"):
        decode_pointcloud2([PointField("x", 0, 7), PointField("y", 4, 7)], 16, 80, False, 4, 5, msg.data)


def _write_pcd(path, xyz, mode):
    h, w = xyz.shape[:2]
    head = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
            f"WIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {w * h}\nDATA {mode}\n")
    flat = xyz.reshape(-1, 3)
    if mode == "ascii":
        body = "\n".join(" ".join("nan" if np.isnan(v) else repr(float(v)) for v in p) for p in flat) + "\n"
        path.write_text(head + body)
    else:
        path.write_bytes(head.encode() + flat.astype("<f4").tobytes())


@pytest.mark.parametrize("mode", ["ascii", "binary"])
def test_pcd_ascii_and_binary(tmp_path, mode):
    xyz = _cloud(3, 4)
    path = tmp_path / f"c_{mode}.pcd"
    _write_pcd(path, xyz, mode)
    np.testing.assert_array_equal(read_pcd(path), xyz)


def test_lzf_literals_and_overlapping_back_references():
    # "abc" literal, then a back reference of 7 bytes at distance 3 (overlapping): abcabcabca
    data = bytes([2]) + b"abc" + bytes([(5 << 5) | 0, 2])
    assert lzf_decompress(data, 10) == b"abcabcabca"
    with pytest.raises(ValueError):
        lzf_decompress(data, 11)


def test_bad_pcd_names_the_key(tmp_path):
    path = tmp_path / "bad.pcd"
    path.write_text("VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 1\nHEIGHT 1\nDATA ascii\n1 2\n")
    with pytest.raises(InputError) as e:
        read_pcd(path)
    assert e.value.key == "FIELDS"


def test_opencv_sample_calibration_loads(data_file):
    cam = load_camera_model(data_file("chessboard_opencv", "left_intrinsics.yml"))
    assert (cam.width, cam.height) == (640, 480)
    assert cam.fx == pytest.approx(535.916, abs=1e-3) and cam.fy == cam.fx
    assert cam.cx == pytest.approx(342.283, abs=1e-3) and cam.cy == pytest.approx(235.571, abs=1e-3)
    assert cam.dist == pytest.approx((-0.26637, -0.038589, 0.0017832, -0.00028122, 0.23839), abs=1e-5)


def test_truncated_binary_pcd(tmp_path):
    path = tmp_path / "short.pcd"
    xyz = _cloud(3, 4)
    _write_pcd(path, xyz, "binary")
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(InputError) as e:
        read_pcd(path)
    assert e.value.key == "DATA"


def test_binary_pcd_with_padding_fields(tmp_path):
    """PCL's PointXYZ is written with a padding field; PointXYZRGB with rgb and padding."""
    xyz = _cloud(2, 3)
    rec = np.zeros(6, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("p1", "u1", (4,)), ("rgb", "<f4"),
                             ("p2", "u1", (4,))])
    rec["x"], rec["y"], rec["z"] = xyz.reshape(-1, 3).T
    head = ("VERSION 0.7\nFIELDS x y z _ rgb _\nSIZE 4 4 4 1 4 1\nTYPE F F F U F U\nCOUNT 1 1 1 4 1 4\n"
            "WIDTH 3\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 6\nDATA binary\n")
    path = tmp_path / "pad.pcd"
    path.write_bytes(head.encode() + rec.tobytes())
    np.testing.assert_array_equal(read_pcd(path), xyz)


_MALFORMED_FILESTORAGE = "%YAML:1.0\n---\ncameraMatrix: [1, 2\n  depthShift: : ]\n"


@pytest.mark.parametrize("load", [load_camera_model, load_depth_correction])
def test_malformed_filestorage_file_is_an_input_error(tmp_path, load):
    path = tmp_path / "calib.yaml"
    path.write_text(_MALFORMED_FILESTORAGE)
    with pytest.raises(InputError) as e:
        load(path)
    assert e.value.file == str(path) and "FileStorage" in str(e.value)


@pytest.mark.parametrize("key", ["width", "height"])
def test_iai_size_that_is_not_finite_names_the_key(tmp_path, key):
    path = tmp_path / "calib_ir.yaml"
    path.write_text("%YAML:1.0\n---\ncameraMatrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                    f"   data: [ 365., 0., 256., 0., 365., 212., 0., 0., 1. ]\n{key}: .nan\n")
    with pytest.raises(InputError) as e:
        load_camera_model(path)
    assert e.value.key == key


@pytest.mark.parametrize("key,line", [("WIDTH", "WIDTH -2"), ("WIDTH", "WIDTH"), ("HEIGHT", "HEIGHT 0"),
                                      ("HEIGHT", "HEIGHT two"), ("DATA", "DATA"), ("SIZE", "SIZE 4 -4 4"),
                                      ("COUNT", "COUNT 1 1 x")])
def test_bad_pcd_header_values_name_the_key(tmp_path, key, line):
    lines = {"FIELDS": "FIELDS x y z", "SIZE": "SIZE 4 4 4", "TYPE": "TYPE F F F", "COUNT": "COUNT 1 1 1",
             "WIDTH": "WIDTH 2", "HEIGHT": "HEIGHT 1", "DATA": "DATA ascii"}
    lines[key] = line
    path = tmp_path / "bad.pcd"
    path.write_text("VERSION 0.7\n" + "\n".join(lines.values()) + "\n1 2 3\n4 5 6\n")
    with pytest.raises(InputError) as e:
        read_pcd(path)
    assert e.value.key == key
