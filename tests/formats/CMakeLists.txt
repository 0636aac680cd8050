# Tests of formats/ (the text rules of every output file).
hrsg_add_test(formats_test SOURCES formats_test.cc LIBS hrsg::formats LABELS unit)
# The output-folder rule of every command with an --out folder (formats/output_folder.h).
hrsg_add_test(output_folder_test SOURCES output_folder_test.cc LIBS hrsg::formats hrsg::test_support LABELS unit)
