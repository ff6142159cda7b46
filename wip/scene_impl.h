/* placeholder: the scene parser is being written */
IMPINN_DEF const char *impinn_scene_default_text(void) { return ""; }
IMPINN_DEF impinn_result impinn_scene_parse(impinn_scene *scene, const char *text, const char *source, impinn_error *err)
{ (void)scene; (void)text; return impinn__fail(err, IMPINN_ERR_PARSE, "%s: parser not written", source); }
IMPINN_DEF impinn_result impinn_scene_load(impinn_scene *scene, const char *path, impinn_error *err)
{ (void)scene; return impinn__fail(err, IMPINN_ERR_IO, "%s: loader not written", path); }
IMPINN_DEF impinn_result impinn_scene_default(impinn_scene *scene, impinn_error *err)
{ impinn_scene_defaults(scene); impinn__ok(err); return IMPINN_OK; }
IMPINN_DEF size_t impinn_scene_to_text(const impinn_scene *scene, char *buf, size_t cap)
{ (void)scene; if (cap) buf[0] = 0; return 0; }
