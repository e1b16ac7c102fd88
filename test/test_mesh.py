"""MeshModel.dat: parsing, face numbering, validation, and precise errors."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest
from conftest import find

from mpi08_ros.dataset import MeshFormatError, read_mesh
from mpi08_ros.demo import synthetic
from mpi08_ros.demo.writers import TextStyle, write_mesh

HEADER = '4 2 2 2\n'
VERTICES = ('0 0 0 1 0.5 2 0.5\n'
            '1 0 0 1 1.0 2 0\n'
            '0 1 0 2 1.0 1 0\n'
            '0 0 1 1 0.25 2 0.75\n')
FACES_1 = '1 2 3\n2 3 4\n'
JOINTS = ('1 0 0 0 1 0 0 0 0\n'
          '2 0 1 0 0 1 0 1 1\n')


def mesh_text(header=HEADER, vertices=VERTICES, faces=FACES_1, joints=JOINTS):
    return header + vertices + faces + joints


def parse(text: str, tmp_path, name='MeshModel.dat'):
    path = tmp_path / name
    path.write_text(text, newline='')
    return read_mesh(path)


def test_demo_mesh_matches_what_the_generator_wrote(demo_dir):
    mesh = read_mesh(find(demo_dir, 'MeshModel.dat'))
    body = synthetic.build_humanoid()
    assert mesh.num_vertices == len(body.vertices)
    assert mesh.num_faces == len(body.faces)
    assert mesh.num_joints == len(synthetic.JOINTS)
    assert mesh.num_skinning_weights == 2
    assert mesh.face_index_base == 1
    np.testing.assert_allclose(mesh.vertices, body.vertices, rtol=1e-9, atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, body.faces)
    np.testing.assert_array_equal(mesh.skin_joint_ids, body.skin_ids)
    assert mesh.root_ids == (0,)
    assert list(mesh.joint_parents) == [parent for _, _, parent, _, _, _ in synthetic.JOINTS]
    assert mesh.warnings == ()


def test_small_mesh_fields(tmp_path):
    mesh = parse(mesh_text(), tmp_path)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [1, 2, 3]])
    np.testing.assert_array_equal(mesh.skin_joint_ids[0], [1, 2])
    np.testing.assert_allclose(mesh.skin_weights[3], [0.25, 0.75])
    np.testing.assert_array_equal(mesh.joint_ids, [1, 2])
    np.testing.assert_array_equal(mesh.joint_parents, [0, 1])
    assert list(mesh.joint_is_ball) == [False, True]
    assert mesh.root_ids == (0,)
    assert mesh.bones() == [(0, 1)]


def test_zero_based_faces_are_detected(tmp_path):
    mesh = parse(mesh_text(faces='0 1 2\n1 2 3\n'), tmp_path)
    assert mesh.face_index_base == 0
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [1, 2, 3]])


def test_ambiguous_face_range_is_taken_as_one_based_with_a_warning(tmp_path):
    mesh = parse(mesh_text(faces='1 2 3\n1 2 3\n'), tmp_path)
    assert mesh.face_index_base == 1
    assert any('both 0-based and 1-based' in w.what for w in mesh.warnings)


@pytest.mark.parametrize('faces, line', [('1 2 5\n2 3 4\n', 6), ('1 2 3\n2 3 -1\n', 7)])
def test_face_id_out_of_range_names_the_line(tmp_path, faces, line):
    with pytest.raises(MeshFormatError, match=rf'MeshModel\.dat:{line}: face vertex id out of '
                       r'range'):
        parse(mesh_text(faces=faces), tmp_path)


def test_faces_using_both_zero_and_n_are_rejected(tmp_path):
    with pytest.raises(MeshFormatError, match='neither 0-based nor 1-based'):
        parse(mesh_text(faces='0 1 2\n2 3 4\n'), tmp_path)


def test_truncated_file_names_the_section(tmp_path):
    text = mesh_text(joints=JOINTS.splitlines(keepends=True)[0])
    with pytest.raises(MeshFormatError, match=r':8: truncated: .* ends in the joint lines'):
        parse(text, tmp_path)


def test_extra_trailing_data_is_an_error(tmp_path):
    with pytest.raises(MeshFormatError, match=r':10: extra data after the 2 joint lines'):
        parse(mesh_text() + '3 0 0 0 1 0 0 2 0\n', tmp_path)


def test_absurd_header_counts_are_refused_before_allocation(tmp_path):
    with pytest.raises(MeshFormatError, match=r':9: truncated: the header declares 999999999999 '
                       r'vertices'):
        parse(mesh_text(header='999999999999 2 2 2\n'), tmp_path)


@pytest.mark.parametrize('vertices, line, token', [
    ('0 0 0 1 0.5 2 0.5\n1 0 x 1 1.0 2 0\n0 1 0 2 1.0 1 0\n0 0 1 1 0.25 2 0.75\n', 3, "'x'"),
    ('0 0 0 1 0.5 2 0.5\n1 0 0 1 1.0 2 0\n0 nan 0 2 1.0 1 0\n0 0 1 1 0.25 2 0.75\n', 4, "'nan'"),
])
def test_bad_numbers_name_line_and_token(tmp_path, vertices, line, token):
    with pytest.raises(MeshFormatError, match=rf':{line}: vertex line .*token \d+ {token}'):
        parse(mesh_text(vertices=vertices), tmp_path)


def test_wrong_number_of_tokens_on_a_line(tmp_path):
    vertices = VERTICES.replace('1 0 0 1 1.0 2 0\n', '1 0 0 1 1.0 2\n')
    with pytest.raises(MeshFormatError, match=r':3: vertex line .* expected 7 numbers, found 6'):
        parse(mesh_text(vertices=vertices), tmp_path)


def test_parent_cycle_is_an_error(tmp_path):
    joints = '1 0 0 0 1 0 0 2 0\n2 0 1 0 0 1 0 1 1\n'
    with pytest.raises(MeshFormatError, match=r'joint parents form a cycle: (1 -> 2 -> 1|2 -> 1 '
                       r'-> 2)'):
        parse(mesh_text(joints=joints), tmp_path)


def test_ball_must_be_zero_or_one(tmp_path):
    joints = JOINTS.replace('0 1 1\n', '0 1 2\n')
    with pytest.raises(MeshFormatError, match=r':9: .*Ball must be 0 or 1, got 2'):
        parse(mesh_text(joints=joints), tmp_path)


def test_duplicate_joint_id(tmp_path):
    joints = '1 0 0 0 1 0 0 0 0\n1 0 1 0 0 1 0 1 1\n'
    with pytest.raises(MeshFormatError, match=r':9: joint id 1 is listed twice'):
        parse(mesh_text(joints=joints), tmp_path)


def test_unknown_skinning_joint_id(tmp_path):
    vertices = VERTICES.replace('1 0 0 1 1.0 2 0\n', '1 0 0 7 1.0 2 0\n')
    with pytest.raises(MeshFormatError, match=r':3: vertex 2: skinning joint id 7 is not a joint'):
        parse(mesh_text(vertices=vertices), tmp_path)


def test_weights_not_summing_to_one_is_a_warning_with_a_count(tmp_path):
    vertices = VERTICES.replace('0 0 1 1 0.25 2 0.75', '0 0 1 1 0.25 2 0.70').replace(
        '0 1 0 2 1.0 1 0', '0 1 0 2 0.9 1 0')
    mesh = parse(mesh_text(vertices=vertices), tmp_path)
    assert [w.what for w in mesh.warnings] == [
        '2 of 4 vertices have skinning weights that do not sum to 1 (off by up to 0.1)']


def test_axes_must_be_unit_vectors(tmp_path):
    with pytest.raises(MeshFormatError, match=r':9: joint 2: rotation axis .* is not a unit'):
        parse(mesh_text(joints=JOINTS.replace('0 1 0 1 1\n', '0 2 0 1 1\n')), tmp_path)
    mesh = parse(mesh_text(joints=JOINTS.replace('0 1 0 1 1\n', '0 1.005 0 1 1\n')), tmp_path)
    np.testing.assert_allclose(np.linalg.norm(mesh.joint_axes, axis=1), 1.0)
    assert any('normalised' in w.what for w in mesh.warnings)


def test_empty_file(tmp_path):
    with pytest.raises(MeshFormatError, match=r'MeshModel\.dat: file is empty'):
        parse('\n\n', tmp_path)


def test_crlf_and_tabs_parse_like_the_plain_file(tmp_path):
    plain = parse(mesh_text(), tmp_path)
    styled = mesh_text().replace(' ', '\t').replace('\n', '\r\n')
    other = parse(styled, tmp_path, name='MeshModel_crlf.dat')
    np.testing.assert_array_equal(plain.vertices, other.vertices)
    np.testing.assert_array_equal(plain.faces, other.faces)


def test_writer_round_trip_with_style_and_zero_based_faces(tmp_path):
    body = synthetic.build_humanoid()
    joints = [(j, p, a, parent, b) for _, j, parent, p, a, b in synthetic.JOINTS]
    path = tmp_path / 'MeshModel.dat'
    write_mesh(path, body.vertices, body.faces, body.skin_ids, body.skin_weights, joints,
               face_base=0, style=TextStyle('\r\n', '\t'))
    assert b'\r\n' in path.read_bytes() and b'\t' in path.read_bytes()
    mesh = read_mesh(path)
    assert mesh.face_index_base == 0
    np.testing.assert_array_equal(mesh.faces, body.faces)


def test_reads_from_a_stream():
    mesh = read_mesh(io.StringIO(mesh_text()))
    assert mesh.num_faces == 2


def test_missing_file_names_it(tmp_path):
    with pytest.raises(MeshFormatError, match=re.escape(str(tmp_path / 'nope.dat')) +
                       ': file not found'):
        read_mesh(tmp_path / 'nope.dat')


def test_a_directory_is_not_a_file(tmp_path):
    (tmp_path / 'MeshModel.dat').mkdir()
    with pytest.raises(MeshFormatError, match='is a directory'):
        read_mesh(tmp_path / 'MeshModel.dat')


def test_comment_lines_are_skipped_and_line_numbers_kept(tmp_path):
    text = '% MeshModel.dat written by hand\n' + mesh_text().replace(
        '1 2 3\n', '# faces\n1 2 3\n', 1)
    mesh = parse(text, tmp_path)
    assert mesh.num_faces == 2
    broken = text.replace('2 3 4\n', '2 3 9\n')
    with pytest.raises(MeshFormatError, match=r':9: face vertex id out of range'):
        parse(broken, tmp_path)
