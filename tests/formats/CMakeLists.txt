# Tests of formats/ (the text rules of every output file).
hrsg_add_test(formats_test SOURCES formats_test.cc LIBS hrsg::formats LABELS unit)
