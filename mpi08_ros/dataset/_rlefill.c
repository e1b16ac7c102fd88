/* Run-length silhouettes (layouts A and B) straight into a row-major H x W mask.
 *
 * numpy needs a np.repeat of the person's box and a strided transpose of it for
 * column-major runs: about 0.13 ms per 1004 x 1004 mask, the largest cost of convert
 * after zstd. This loop clears the mask and writes the person's pixels, 0.05 ms, with
 * the GIL released. Optional: without it (a pure-Python install) numpy decodes the
 * same pixels (mpi08_ros.dataset.rle.fill_mask); the tests compare the two.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

static int fill_runs(uint8_t *out, Py_ssize_t height, Py_ssize_t width, const int32_t *stream,
                     Py_ssize_t count, int layout_b, int column) {
    const Py_ssize_t total = height * width;
    Py_ssize_t pos = 0, first = 0;
    int person = 0; /* layout A: the first run is background */
    memset(out, 0, (size_t)total);
    if (layout_b) {
        if (count == 0 || (stream[0] != 0 && stream[0] != 1)) return -1;
        person = stream[0] == 1;
        first = 1;
    }
    for (Py_ssize_t i = first; i < count; i++, person = !person) {
        const Py_ssize_t length = stream[i];
        if (length < 0 || length > total - pos) return -1;
        if (person && length) {
            if (!column) {
                memset(out + pos, 255, (size_t)length);
            } else {
                Py_ssize_t col = pos / height, row = pos % height;
                uint8_t *pixel = out + row * width + col;
                for (Py_ssize_t k = 0; k < length; k++) {
                    *pixel = 255;
                    if (++row == height) { /* the run goes on at the top of the next column */
                        row = 0;
                        pixel = out + ++col;
                    } else {
                        pixel += width;
                    }
                }
            }
        }
        pos += length;
    }
    return 0;
}

static PyObject *fill(PyObject *self, PyObject *args) {
    Py_buffer out, stream;
    Py_ssize_t height, width;
    int layout_b, column, status;
    (void)self;
    if (!PyArg_ParseTuple(args, "w*y*nnpp", &out, &stream, &height, &width, &layout_b, &column))
        return NULL;
    if (height <= 0 || width <= 0 || out.len != height * width || stream.len % 4 || !PyBuffer_IsContiguous(&out, 'C') ||
        !PyBuffer_IsContiguous(&stream, 'C')) {
        PyBuffer_Release(&out);
        PyBuffer_Release(&stream);
        PyErr_SetString(PyExc_ValueError, "fill: out must be H*W contiguous bytes and the "
                                          "stream contiguous int32");
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    status = fill_runs((uint8_t *)out.buf, height, width, (const int32_t *)stream.buf,
                       stream.len / 4, layout_b, column);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&out);
    PyBuffer_Release(&stream);
    if (status) {
        PyErr_SetString(PyExc_ValueError, "fill: the runs do not fit the image");
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"fill", fill, METH_VARARGS,
     "fill(out, stream, height, width, layout_b, column): decode int32 runs (layout A, or B "
     "when layout_b) in column-major (column) or row-major order into the H*W bytes of out, "
     "255 = person."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rlefill", NULL, -1, methods};

PyMODINIT_FUNC PyInit__rlefill(void) { return PyModule_Create(&module); }
