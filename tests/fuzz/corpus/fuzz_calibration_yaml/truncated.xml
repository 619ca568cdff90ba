<?xml version="1.0"?>
<opencv_storage>
<C1><K type_id="opencv-matrix"><rows>3</rows><cols>3